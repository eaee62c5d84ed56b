"""Configuration of a serial source."""

from __future__ import annotations

from dataclasses import dataclass, field

from poseaug_stream.errors import InputError
from poseaug_stream.stream.protocol.messages import SENSOR_SITES, SITE_IDS
from poseaug_stream.stream.protocol_table import describe
from poseaug_stream.stream.sources.link import ReconnectPolicy


@dataclass(frozen=True)
class SerialSourceConfig:
    """One serial port.

    Attributes:
        port: a device path (``/dev/ttyUSB0``, a pty such as the mock device's link) or any
            pyserial URL (``loop://``, ``spy://...``, ``socket://host:port``).
        baudrate: 921600 by default: six sensors with gyro at 60 Hz need 87.6 kbit/s
            (PROTOCOL.md 3.1) and 200 Hz needs 292 kbit/s; ptys ignore it.
        protocol: a name of :data:`~poseaug_stream.stream.protocol_table.PROTOCOL_TABLE`
            ("poseaug", "bno08x_rvc" (115200 baud, 100 Hz) or "witmotion").
        site: the sensor's site for single-sensor protocols (ignored for "poseaug").
        sites: the sites expected before the device says (``device_info``) for "poseaug".
        rate_hz: the nominal rate until the device says.
        start_streaming: send ``cmd_get_info`` and ``cmd_start`` on every (re)connection.
        reconnect: backoff when the port disappears.
    """

    port: str
    baudrate: int = 921600
    protocol: str = "poseaug"
    site: str = SENSOR_SITES[0]
    sites: tuple[str, ...] = SENSOR_SITES
    rate_hz: float = 60.0
    start_streaming: bool = True
    reconnect: ReconnectPolicy = field(default_factory=ReconnectPolicy)

    def __post_init__(self) -> None:
        if not self.port:
            raise InputError(None, "port", "empty serial port name")
        describe(self.protocol, self.port)  # an unknown protocol is an InputError naming the port
        if self.baudrate <= 0:
            raise InputError(self.port, "baudrate", f"must be > 0, got {self.baudrate}")
        if self.rate_hz <= 0:
            raise InputError(self.port, "rate_hz", f"must be > 0, got {self.rate_hz}")
        for s in (self.site, *self.sites):
            if s not in SITE_IDS:
                raise InputError(self.port, "site", f"unknown site {s!r}; known: {list(SITE_IDS)}")
