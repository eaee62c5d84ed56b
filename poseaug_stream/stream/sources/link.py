"""What serial and HID sources share: a byte link that may drop, a decoder, commands, reconnects.

:class:`LinkSource` turns a byte link (open / read bytes / write bytes / close, implemented by
the serial and HID sources) into stamped frames. When the link fails (unplug, the pty's far end
closed, an I/O error) it is closed, counted and reopened with exponential backoff; the read loop
never sees an exception. One decoder serves all connections: it is reset at each (no half frame
survives a replug), and its sequence tracker, which spans connections, counts the frames the
outage cost and keeps ``time_us`` monotonic (a device that restarted is recognised). On every
(re)connection our protocol's device is sent ``cmd_get_info`` and ``cmd_start``
(idempotent, resent after 200 ms without an ack; a ``cmd_start`` never acknowledged before any
sample arrived makes :meth:`Source.read` raise ``CommandTimeout``, see :mod:`.commands`).

A link whose far end closed (a pty whose master went away gives EIO: the mock or virtual device
finished its file) is reported as "device finished" at INFO level, not as a lost link: the source
still reopens it, so a device that comes back is picked up. Malformed frames are passed on (as
:class:`MalformedFrame`) for sequence accounting and logged once per kind; a rejected
``device_info`` leaves the last good description in place.
"""

from __future__ import annotations

import abc
import errno
import logging
import time
from dataclasses import dataclass, replace

from poseaug_stream.errors import InputError
from poseaug_stream.stream.protocol.messages import DeviceInfo, MalformedFrame, MsgType, site_name
from poseaug_stream.stream.protocol_table import PROTOCOL_TABLE, describe
from poseaug_stream.stream.sources.base import Arrival, Source, SourceInfo, SourceStats
from poseaug_stream.stream.sources.commands import CommandChannel

log = logging.getLogger(__name__)

#: Byte protocols a link can carry: ours, or a commodity sensor's (one sensor per link).
PROTOCOLS = tuple(PROTOCOL_TABLE)


class LinkLost(Exception):
    """The link failed; the source closes it and reconnects (never escapes :meth:`Source.read`)."""


def far_end_closed(exc: BaseException) -> bool:
    """True when ``exc`` (or what caused it) is EIO: on a pty, the far end closed its side.

    pyserial wraps the OSError in a SerialException that keeps only its text, hence the text test.
    """
    seen = 0
    while exc is not None and seen < 8:
        if getattr(exc, "errno", None) == errno.EIO or f"[Errno {errno.EIO}]" in str(exc):
            return True
        exc = exc.__cause__ or exc.__context__
        seen += 1
    return False


@dataclass(frozen=True)
class ReconnectPolicy:
    """Backoff between attempts to reopen a lost link.

    The first retry comes soon (a replugged USB-serial adapter is back within 0.1-0.5 s), then
    the wait grows by ``factor`` up to ``max_s`` so a device left unplugged costs almost nothing.
    ``connect_timeout_s`` is how long :meth:`Source.connect` keeps trying when the link is not
    there at start (0: fail at once with :class:`InputError`).
    """

    initial_s: float = 0.05
    max_s: float = 1.0
    factor: float = 1.5
    connect_timeout_s: float = 0.0

    def __post_init__(self) -> None:
        if not (0 < self.initial_s <= self.max_s) or self.factor < 1 or self.connect_timeout_s < 0:
            raise ValueError("need 0 < initial_s <= max_s, factor >= 1 and connect_timeout_s >= 0")


class LinkSource(Source):
    """A :class:`Source` over a byte link; subclasses implement the four ``_link_*`` methods."""

    def __init__(self, info: SourceInfo, protocol: str = "poseaug", site_id: int = 0,
                 reconnect: ReconnectPolicy = ReconnectPolicy(), start_streaming: bool = True):
        super().__init__()
        self.description = describe(protocol, info.name)
        protocol = self.description.name
        self._info = replace(info, protocol=protocol)
        self.protocol = protocol
        self.site_id = int(site_id)
        self.reconnect = reconnect
        self.start_streaming = start_streaming and self.description.commands
        self._stats = SourceStats()
        self._decoder = self.description.new_decoder(self.site_id)
        self._decoder.sequence.rate_hz = self._info.rate_hz  # sizes outages beyond the seq range
        self._up = False
        self._link_no = -1
        self._lost_at: float | None = None
        self._next_retry = 0.0
        self._backoff = reconnect.initial_s
        self.commands = CommandChannel(self._write_or_lose, name=self._info.name)
        self.device_info: DeviceInfo | None = None
        self._malformed_logged: set[str] = set()

    # -- what subclasses implement ------------------------------------------------------------

    @abc.abstractmethod
    def _link_open(self) -> None:
        """Open the link; raise ``OSError`` (or LinkLost) when it is not there."""

    @abc.abstractmethod
    def _link_close(self) -> None:
        """Close the link; must not raise."""

    @abc.abstractmethod
    def _link_read(self, timeout_s: float) -> bytes:
        """Bytes available now, waiting at most ``timeout_s`` for the first; raise LinkLost on failure."""

    @abc.abstractmethod
    def _link_write(self, data: bytes) -> None:
        """Write ``data``; raise LinkLost on failure."""

    # -- Source --------------------------------------------------------------------------------

    @property
    def info(self) -> SourceInfo:
        return self._info

    @property
    def link_up(self) -> bool:
        return self._connected and self._up

    @property
    def stats(self) -> SourceStats:
        # fresh containers: the decoder counters are added into the copy, never into _stats
        s = replace(self._stats, outages=list(self._stats.outages), frames_by_type={}, malformed_by_field={})
        s.add(self._decoder.stats)
        s.commands_sent, s.command_resends = self.commands.sent, self.commands.resends
        s.command_timeouts, s.acks = self.commands.timeouts, self.commands.acks
        return s

    def _open(self) -> None:
        deadline = time.perf_counter() + self.reconnect.connect_timeout_s
        while True:
            try:
                self._bring_link_up()
                return
            except (OSError, LinkLost) as exc:
                self._stats.open_failures += 1
                if time.perf_counter() >= deadline:
                    raise InputError(self._info.name, None, f"cannot open ({exc})") from exc
                time.sleep(min(self.reconnect.initial_s, max(0.0, deadline - time.perf_counter())))

    def _close(self) -> None:
        if self._up:
            self._link_close()
            self._up = False

    def _read(self, timeout_s: float) -> list[Arrival]:
        if not self._up:
            self._retry(timeout_s)
            if not self._up:
                return []
        try:
            data = self._link_read(timeout_s)
        except LinkLost as exc:
            self._lose(str(exc), finished=far_end_closed(exc))
            return []
        if not data:
            self._poll_commands()
            return []
        arrival = time.perf_counter()
        if self.raw_listener is not None:
            self.raw_listener(data)
        frames = self._decoder.feed(data)
        decoded = time.perf_counter()
        out = []
        for f in frames:
            if isinstance(f, DeviceInfo):
                self._on_device_info(f)
            elif isinstance(f, MalformedFrame):
                self._on_malformed(f)
            self.commands.on_frame(f)
            out.append(Arrival(f, arrival, self._link_no, decoded))
        self._poll_commands()
        return out

    # -- link state ----------------------------------------------------------------------------

    def _bring_link_up(self) -> None:
        self._link_open_impl()
        self._up = True
        self._link_no += 1
        self._stats.connects += 1
        self._backoff = self.reconnect.initial_s
        if self._lost_at is not None:
            back = time.perf_counter()
            self._stats.reconnects += 1
            self._stats.disconnected_s += back - self._lost_at
            self._stats.outages = (self._stats.outages + [(self._lost_at, back)])[-32:]
            log.warning("%s: reconnected after %.2f s", self._info.name, back - self._lost_at)
            self._lost_at = None
        if self.start_streaming:
            self.commands.send(MsgType.CMD_GET_INFO)
            self.commands.send(MsgType.CMD_START, required=True)  # never acked, no sample: CommandTimeout

    def _link_open_impl(self) -> None:
        self._decoder.reset()  # a new link: no partial frame, the sequence carries on
        try:
            self._link_open()
        except BaseException:
            self._link_close()
            raise

    def _retry(self, timeout_s: float) -> None:
        now = time.perf_counter()
        if now < self._next_retry:
            time.sleep(max(0.0, min(timeout_s, self._next_retry - now)))
            if time.perf_counter() < self._next_retry:
                return
        try:
            self._bring_link_up()
        except (OSError, LinkLost):
            self._stats.open_failures += 1
            self._next_retry = time.perf_counter() + self._backoff
            self._backoff = min(self.reconnect.max_s, self._backoff * self.reconnect.factor)

    def _lose(self, reason: str, finished: bool = False) -> None:
        """Close a failed link and schedule its reopening. ``finished``: the far end closed it
        (EIO), which is how every replay of a mock device ends, so it is not worth a warning."""
        if not self._up:
            return
        if self._decoder.pending_bytes:
            self._stats.torn_frames += 1  # a frame cut off by the outage
        self._decoder.reset()
        self._link_close()
        self._up = False
        self.commands.clear()
        self._stats.disconnects += 1
        self._lost_at = time.perf_counter()
        self._next_retry = self._lost_at + self._backoff
        if finished:
            log.info("%s: device finished (the far end closed the link: %s); reopening if it comes back",
                     self._info.name, reason)
        else:
            log.warning("%s: link lost (%s); reconnecting", self._info.name, reason)

    def _write_or_lose(self, data: bytes) -> None:
        if not self._up:
            return
        try:
            self._link_write(data)
        except LinkLost as exc:
            self._lose(str(exc))

    def _poll_commands(self) -> None:
        if self._up:
            self.commands.poll()

    def _on_malformed(self, frame: MalformedFrame) -> None:
        # Counted by the decoder; logged once per kind so a hostile device cannot flood the log.
        if frame.key in self._malformed_logged:
            return
        self._malformed_logged.add(frame.key)
        keep = " (keeping the last good device description)" if frame.msg_type == MsgType.DEVICE_INFO else ""
        log.warning("%s: malformed frame dropped: %s%s; counting further ones", self._info.name, frame.reason, keep)

    def _on_device_info(self, info: DeviceInfo) -> None:
        self.device_info = info
        self._info = replace(self._info, sites=tuple(site_name(i) for i in info.site_ids),
                             rate_hz=float(info.sample_rate_hz), has_gyro=info.has_gyro)
        self._decoder.sequence.rate_hz = self._info.rate_hz
