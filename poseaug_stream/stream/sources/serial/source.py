"""A serial port as a source: pyserial for the port, a protocol decoder for the bytes.

Ports are opened through ``serial.serial_for_url``, so device paths, ptys and pyserial URLs
(``loop://``, ``spy://``, ``socket://``) all work. Reads wait with ``select`` on the port's
descriptor and then take exactly what is buffered, so a frame is decoded as soon as its last
byte is in (no read-size or inter-byte timeout adds latency). A port that errors or disappears
(unplug, the mock device's disconnect) is reopened with backoff by :class:`LinkSource`.
"""

from __future__ import annotations

import errno
import select
import termios

import serial

from poseaug_stream.stream.protocol.messages import SITE_IDS
from poseaug_stream.stream.protocol_table import describe
from poseaug_stream.stream.sources.base import SourceInfo
from poseaug_stream.stream.sources.link import LinkLost, LinkSource
from poseaug_stream.stream.sources.serial.config import SerialSourceConfig
from poseaug_stream.stream.sources.serial.probe import permission_hint

# Ports without a descriptor (loop://, socket://) are polled with this read timeout instead.
_POLL_TIMEOUT_S = 0.005


class SerialSource(LinkSource):
    """Frames from one serial port (see :class:`SerialSourceConfig`)."""

    def __init__(self, config: SerialSourceConfig):
        self.config = config
        protocol = describe(config.protocol, config.port)
        sites = (config.site,) if protocol.single_sensor else config.sites
        info = SourceInfo(name=f"serial:{config.port}", kind="serial", sites=tuple(sites), rate_hz=config.rate_hz,
                          protocol=protocol.name, has_gyro=protocol.has_gyro)
        super().__init__(info, protocol=config.protocol, site_id=SITE_IDS[config.site], reconnect=config.reconnect,
                         start_streaming=config.start_streaming)
        self._port = None
        self._fd: int | None = None

    def fileno(self) -> int | None:
        return self._fd if self.link_up else None

    def _link_open(self) -> None:
        try:
            self._port = serial.serial_for_url(self.config.port, baudrate=self.config.baudrate,
                                               timeout=_POLL_TIMEOUT_S)
        except serial.SerialException as exc:
            if exc.errno == errno.EACCES:  # say what to do (LinkSource reports it as "cannot open (...)")
                raise OSError(errno.EACCES, permission_hint(self.config.port)) from exc
            raise
        # URL ports (loop://, socket://, ...) have no descriptor to select() on: the source then
        # polls with the read timeout. io.UnsupportedOperation is both an OSError and a ValueError.
        fileno = getattr(self._port, "fileno", None)
        try:
            fd = fileno() if fileno is not None else None
        except (OSError, ValueError):
            fd = None
        self._fd = fd if isinstance(fd, int) else None

    def _link_close(self) -> None:
        port, self._port, self._fd = self._port, None, None
        if port is not None:
            try:
                port.close()
            except Exception:  # closing a port whose device vanished may fail in many ways; it is closed
                pass

    def _link_read(self, timeout_s: float) -> bytes:
        port = self._port
        try:
            if self._fd is not None:
                ready, _, _ = select.select([self._fd], [], [], max(0.0, timeout_s))
                if not ready:
                    return b""
                n = port.in_waiting
                if n == 0:
                    raise LinkLost("port readable but no data: device disconnected")
                return port.read(n)
            data = port.read(max(1, port.in_waiting)) if timeout_s > 0 or port.in_waiting else b""
            n = port.in_waiting
            return data + port.read(n) if n else data
        except LinkLost:
            raise
        except (OSError, termios.error, serial.SerialException) as exc:
            raise LinkLost(str(exc)) from exc

    def _link_write(self, data: bytes) -> None:
        try:
            self._port.write(data)
        except (OSError, termios.error, serial.SerialException) as exc:
            raise LinkLost(str(exc)) from exc
