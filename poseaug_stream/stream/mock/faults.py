"""Fault injection for the mock device: dropped frames, corrupted bytes, timing jitter, disconnects,
and host commands lost on the way in.

Pure and seeded (no port, no clock): :meth:`FaultInjector.frame` decides what happens to one
``imu_sample`` frame's wire bytes, :meth:`FaultInjector.command` whether a received command is
lost. Frame faults touch IMU frames only, never the control frames
(``device_info``, ``status``, ``ack``), and never the last frame of a replay, so a receiver's
sequence accounting closes exactly: IMU frames received + frames counted as dropped = IMU frames
the device produced. Corruption replaces bytes of the COBS body (any value, 0x00 included, which
splits the frame) but not the frame's delimiter, so one corrupted frame costs that frame only.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np


@dataclass(frozen=True)
class FaultConfig:
    """What goes wrong on the wire.

    Attributes:
        drop: probability that an IMU frame is not sent (its seq is still used).
        corrupt: probability that each byte of an IMU frame is replaced by a random other value
            (0.001 hits ~14 % of 146-byte six-sensor frames).
        jitter_ms: each frame is written up to this late (uniform, independently per frame: a late
            frame does not delay the next beyond its own due time); the device timestamps stay
            exact, as a real device's sampling clock would.
        disconnect_at_s: device-clock times (s since the stream started) at which the device is
            unplugged: the pty closes and its link disappears.
        disconnect_for_s: wall-clock seconds each disconnect lasts before the device reappears.
        drop_commands: the first N command frames from the host (resends included) are lost on
            the way in: no effect, no ack (the host must resend, PROTOCOL.md 3.4).
        seed: the random generator's seed.
    """

    drop: float = 0.0
    corrupt: float = 0.0
    jitter_ms: float = 0.0
    disconnect_at_s: tuple[float, ...] = ()
    disconnect_for_s: float = 1.0
    drop_commands: int = 0
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("drop", "corrupt"):
            v = getattr(self, name)
            if not (math.isfinite(v) and 0.0 <= v < 1.0):
                raise ValueError(f"{name} must be a probability in [0, 1), got {v}")
        if not (math.isfinite(self.jitter_ms) and self.jitter_ms >= 0):
            raise ValueError(f"jitter_ms must be >= 0, got {self.jitter_ms}")
        if self.disconnect_for_s < 0 or any(t < 0 for t in self.disconnect_at_s):
            raise ValueError("disconnect times and duration must be >= 0")
        if isinstance(self.drop_commands, bool) or not isinstance(self.drop_commands, int) or self.drop_commands < 0:
            raise ValueError(f"drop_commands must be an integer >= 0, got {self.drop_commands!r}")
        object.__setattr__(self, "disconnect_at_s", tuple(sorted(float(t) for t in self.disconnect_at_s)))

    @property
    def any(self) -> bool:
        return bool(self.drop or self.corrupt or self.jitter_ms or self.disconnect_at_s or self.drop_commands)

    def as_json(self) -> dict:
        return asdict(self)


@dataclass
class FaultStats:
    dropped: int = 0
    corrupted_frames: int = 0
    corrupted_bytes: int = 0
    commands_dropped: int = 0

    def as_dict(self) -> dict:
        return asdict(self)


class FaultInjector:
    """Seeded decisions per IMU frame: ``frame(wire, last) -> bytes | None`` (None = dropped),
    ``delay_s()`` for the write time, and ``command() -> bool`` (True = lose this command)."""

    def __init__(self, config: FaultConfig):
        self.config = config
        self.stats = FaultStats()
        self._rng = np.random.default_rng(config.seed)

    def frame(self, wire: bytes, last: bool = False) -> bytes | None:
        cfg = self.config
        if last:
            return wire
        if cfg.drop and self._rng.random() < cfg.drop:
            self.stats.dropped += 1
            return None
        if cfg.corrupt:
            body = len(wire) - 1  # keep the trailing 0x00 delimiter
            hits = np.flatnonzero(self._rng.random(body) < cfg.corrupt)
            if hits.size:
                buf = np.frombuffer(wire, np.uint8).copy()
                # a different value: add 1..255 modulo 256
                buf[hits] = (buf[hits].astype(np.int32) + self._rng.integers(1, 256, hits.size)) % 256
                self.stats.corrupted_frames += 1
                self.stats.corrupted_bytes += int(hits.size)
                return buf.tobytes()
        return wire

    def command(self) -> bool:
        """True while the first ``drop_commands`` received commands are being lost."""
        if self.stats.commands_dropped < self.config.drop_commands:
            self.stats.commands_dropped += 1
            return True
        return False

    def delay_s(self) -> float:
        j = self.config.jitter_ms
        return float(self._rng.random() * j * 1e-3) if j else 0.0
