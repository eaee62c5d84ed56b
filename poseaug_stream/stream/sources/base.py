"""The source interface: where live IMU frames come from (serial, HID, replay, merged devices).

In the spirit of BrainFlow's boards and lerobot's cameras: one small abstract class, one folder
per implementation. Every source

- describes what it will produce before it connects (:attr:`Source.info`: sensor sites in sample
  order, nominal rate, protocol and frame layout);
- has the shared lifecycle ``open()`` / ``close()`` / ``is_open`` and is a context
  manager; reading an unconnected source raises :class:`~poseaug_stream.errors.NotConnectedError`;
- returns decoded protocol frames stamped with their host arrival time (:class:`Arrival`), so the
  pipeline can measure latency from byte arrival to pose out;
- keeps counters (:class:`SourceStats`) and never raises on bad bytes or a lost link: links that
  drop are reopened with backoff and the outage is reported in the counters.

Conventions: quaternions wxyz sensor-to-inertial (the sensor's fusion frame), accelerations
sensor-frame specific force in m/s^2 (gravity included), device times in microseconds, host
times in seconds of ``time.perf_counter()`` (CLOCK_MONOTONIC on Linux).
"""

from __future__ import annotations

import abc
from dataclasses import asdict, dataclass, field, fields
from typing import Callable

from poseaug_stream.errors import NotConnectedError
from poseaug_stream.stream.protocol.messages import SENSOR_SITES, Frame
from poseaug_stream.stream.protocol.stats import DecoderStats

#: What an ``imu_sample`` carries (PROTOCOL.md section 3.1), stated once for every source.
FRAME_LAYOUT = ("imu_sample: N sensors x (site_id, status, quat_wxyz sensor-to-inertial Q14, "
                "acc sensor-frame specific force m/s^2, optional gyro rad/s), device clock in us")


@dataclass(frozen=True)
class SourceInfo:
    """What a source produces, known before it connects (updated from ``device_info`` after).

    Attributes:
        name: e.g. ``"serial:/tmp/poseaug-tty"``.
        kind: "serial", "hid", "replay" or "merged".
        sites: sensor sites in sample order (names of the protocol's site table).
        rate_hz: nominal sample rate.
        protocol: "poseaug" (our wire protocol) or an adapter ("bno08x_rvc", "witmotion").
        has_gyro: whether samples carry angular rates (None: not known before the device says).
        frame_layout: a one-line description of a frame.
    """

    name: str
    kind: str
    sites: tuple[str, ...] = SENSOR_SITES
    rate_hz: float = 60.0
    protocol: str = "poseaug"
    has_gyro: bool | None = None
    frame_layout: str = FRAME_LAYOUT

    def as_json(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class Arrival:
    """One decoded frame and when its last byte reached the host.

    Attributes:
        frame: :class:`~poseaug_stream.stream.protocol.ImuSample`, ``DeviceInfo``, ``Status``,
            ``Ack``, ``Command`` (only on loop-back ports) or ``UnknownFrame``.
        arrival_s: host time (``time.perf_counter()``) right after the read that completed it.
        link: connection number: 0 for the first connection, +1 at every reconnect.
        decoded_s: host time the decoder had the read's chunk decoded (None: decoded before
            ``arrival_s``, a replay; for the pipeline's per-stage latency).
    """

    frame: Frame
    arrival_s: float
    link: int = 0
    decoded_s: float | None = None


_DECODER_FIELDS = frozenset(f.name for f in fields(DecoderStats))


@dataclass
class SourceStats(DecoderStats):
    """Counters of a source, summed over all its connections: the decoder counters of
    :class:`~poseaug_stream.stream.protocol.stats.DecoderStats` (``bytes_in``, ``frames_seen``,
    ``frames`` delivered, ``crc_errors``, ``cobs_errors``, ``length_errors``, ``resyncs``,
    ``malformed``, ``version_errors``, ``duplicates`` dropped by the decoder, ...) and:

    ``bad_reports`` (HID), ``torn_frames`` (a partial frame cut off by a lost link),
    ``frames_pending`` (decoded but not yet handed out: a replay stopped early). Link level:
    ``connects`` (successful opens), ``reconnects`` (opens after a lost link), ``disconnects``
    (links lost), ``open_failures``, ``disconnected_s`` (total outage time), ``outages``
    ((lost_at, back_at) host times of the last outages, at most 32 kept). Commands:
    ``commands_sent``, ``command_resends``, ``command_timeouts``, ``acks``.
    """

    bad_reports: int = 0
    torn_frames: int = 0
    frames_pending: int = 0
    connects: int = 0
    reconnects: int = 0
    disconnects: int = 0
    open_failures: int = 0
    disconnected_s: float = 0.0
    outages: list[tuple[float, float]] = field(default_factory=list)
    commands_sent: int = 0
    command_resends: int = 0
    command_timeouts: int = 0
    acks: int = 0

    @classmethod
    def of_decoder(cls, decoder: DecoderStats, **kw) -> "SourceStats":
        """Source counters starting from a decoder's (copied), plus the fields in ``kw``."""
        out = cls(**kw)
        out.add(decoder)
        return out

    def add(self, other: DecoderStats) -> None:
        """Add ``other``'s counters to these: a decoder's, or all of another source's (merged sources)."""
        DecoderStats.add(self, other)
        if not isinstance(other, SourceStats):
            return
        for f in fields(SourceStats):
            if f.name in _DECODER_FIELDS:
                continue
            if f.name == "outages":
                self.outages = (self.outages + list(other.outages))[-32:]
            else:
                setattr(self, f.name, getattr(self, f.name) + getattr(other, f.name))


class Source(abc.ABC):
    """A live (or replayed) stream of protocol frames. Subclasses implement the ``_`` methods.

    >>> with SerialSource(SerialSourceConfig("/tmp/poseaug-tty")) as src:
    ...     for arrival in src.read(timeout_s=0.05):
    ...         ...
    """

    #: Set by the pipeline to receive every raw chunk read (for the recorder's raw-bytes file).
    raw_listener: Callable[[bytes], None] | None = None

    def __init__(self) -> None:
        self._connected = False

    @property
    @abc.abstractmethod
    def info(self) -> SourceInfo:
        """What this source produces (valid before :meth:`open`)."""

    @property
    @abc.abstractmethod
    def stats(self) -> SourceStats:
        """Counters so far (a snapshot)."""

    @property
    def is_open(self) -> bool:
        """True between :meth:`open` and :meth:`close` (even while a link is being reopened)."""
        return self._connected

    @property
    def link_up(self) -> bool:
        """True while the underlying link delivers bytes (False during an outage)."""
        return self._connected

    @property
    def exhausted(self) -> bool:
        """True when a finite source (a replay) has delivered everything."""
        return False

    def open(self) -> None:
        """Open the source. Raises an error of :mod:`poseaug_stream.errors` when it cannot start."""
        if self._connected:
            return
        self._open()
        self._connected = True

    def close(self) -> None:
        """Close the source for good; safe to call twice."""
        if not self._connected:
            return
        try:
            self._close()
        finally:
            self._connected = False

    def read(self, timeout_s: float = 0.05) -> list[Arrival]:
        """Frames that arrived, waiting at most ``timeout_s`` for the first byte (0 = do not wait).

        Never raises on bad data or a lost link (those are counted); raises
        :class:`NotConnectedError` when the source is not connected.
        """
        if not self._connected:
            raise NotConnectedError(f"{self.info.name}: read() before open() (or after close())")
        return self._read(timeout_s)

    def fileno(self) -> int | None:
        """A descriptor to ``select()`` on for readability, or None (merged sources poll then)."""
        return None

    @abc.abstractmethod
    def _open(self) -> None: ...

    @abc.abstractmethod
    def _close(self) -> None: ...

    @abc.abstractmethod
    def _read(self, timeout_s: float) -> list[Arrival]: ...

    def __enter__(self) -> "Source":
        self.open()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        state = "connected" if self._connected else "disconnected"
        return f"<{type(self).__name__} {self.info.name} ({state})>"
