"""A replay as a source: bytes through the real decoder, frames released on their device clock.

``ReplaySource.from_imu(imu)`` encodes a sensor-frame ImuSequence with the protocol encoder
(as the mock device does) and ``from_bytes(raw)`` takes a recorded byte stream (``out.raw``
of a recording, a capture); both are decoded by :class:`StreamDecoder` up front and released
at ``speed`` times their device-clock rate (``speed=0``: as fast as they are read). Malformed
frames are released too (as :class:`MalformedFrame`, for the pipeline's sequence accounting);
an out-of-range ``device_info`` is one of them, so the rate comes from the first good one. For
programs and tests that want the live path without a pty; the mock device is the real thing.
"""

from __future__ import annotations

import logging
import time
from pathlib import Path

from poseaug_stream.data.imu_sequence import ImuSequence
from poseaug_stream.stream.protocol.capture import encode_imu_sequence
from poseaug_stream.stream.protocol.decoder import StreamDecoder
from poseaug_stream.stream.protocol.messages import DeviceInfo, ImuSample, MalformedFrame, site_name
from poseaug_stream.stream.sources.base import Arrival, Source, SourceInfo, SourceStats

log = logging.getLogger(__name__)


class ReplaySource(Source):
    """Frames of a byte stream released in device time (see the module docstring)."""

    def __init__(self, wire: bytes, name: str = "replay", speed: float = 1.0, rate_hz: float = 60.0,
                 sites: tuple[str, ...] | None = None, batch: int = 64):
        super().__init__()
        if speed < 0:
            raise ValueError("speed must be >= 0")
        dec = StreamDecoder(yield_malformed=True)
        self._frames = dec.feed(bytes(wire))
        self._decoder_stats = dec.stats
        for key, count in dec.stats.malformed_by_field.items():
            first = next(f for f in self._frames if isinstance(f, MalformedFrame) and f.key == key)
            log.warning("replay:%s: %d malformed frame(s) dropped, first: %s", name, count, first.reason)
        first = next((f for f in self._frames if isinstance(f, ImuSample)), None)
        info = next((f for f in self._frames if isinstance(f, DeviceInfo)), None)
        if sites is None:
            sites = tuple(site_name(i) for i in first.site_ids) if first is not None else ()
        if info is not None:
            rate_hz = float(info.sample_rate_hz)
        self._info = SourceInfo(name=f"replay:{name}", kind="replay", sites=tuple(sites), rate_hz=float(rate_hz),
                                has_gyro=None if first is None else first.gyro_rad_s is not None)
        self.speed = float(speed)
        self.batch = int(batch)
        self.raw = bytes(wire)
        self._i = 0
        self._t0 = 0.0
        self._time0 = self._frames[0].time_us if self._frames else 0

    @classmethod
    def from_imu(cls, imu: ImuSequence, speed: float = 1.0, start_seq: int = 0, **kw) -> "ReplaySource":
        """``sites`` (default: the sequence's) is what the source announces before connecting."""
        kw.setdefault("sites", imu.sites)
        return cls(encode_imu_sequence(imu, start_seq=start_seq), name=imu.name or "imu", speed=speed,
                   rate_hz=imu.fps, **kw)

    @classmethod
    def from_file(cls, path: str | Path, speed: float = 1.0, **kw) -> "ReplaySource":
        return cls(Path(path).read_bytes(), name=Path(path).name, speed=speed, **kw)

    @property
    def info(self) -> SourceInfo:
        return self._info

    @property
    def stats(self) -> SourceStats:
        d = self._decoder_stats
        return SourceStats.of_decoder(d, frames_pending=len(self._frames) - self._i,
                                      connects=1 if self.is_open or self._i else 0)

    @property
    def exhausted(self) -> bool:
        return self._i >= len(self._frames)

    def _open(self) -> None:
        self._i = 0
        self._t0 = time.perf_counter()
        if self.raw_listener is not None:
            self.raw_listener(self.raw)

    def _close(self) -> None:
        pass

    def _read(self, timeout_s: float) -> list[Arrival]:
        out = []
        while self._i < len(self._frames) and len(out) < self.batch:
            f = self._frames[self._i]
            if self.speed > 0:
                due = self._t0 + (f.time_us - self._time0) * 1e-6 / self.speed
                wait = due - time.perf_counter()
                if wait > 0:
                    if out or wait > timeout_s:
                        if not out:
                            time.sleep(timeout_s)
                        break
                    time.sleep(wait)
            out.append(Arrival(f, time.perf_counter(), 0))
            self._i += 1
        return out
