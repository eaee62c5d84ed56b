"""Several single-sensor devices (six RVC boards on six ports) merged into one multi-sensor stream.

Each board has its own clock (or none: RVC timestamps are frame counts), its own port and its own
transport jitter, so samples are merged on the *host* clock: every source's device times are
mapped to the host clock by its own :class:`~poseaug_stream.stream.sync.ClockMapper` (offset and
drift from the lower envelope of arrival times, so jitter does not move them). The first source
paces the output: for each of its samples (time ``t``), every other source contributes the
sample nearest to ``t`` within ``tolerance_s`` (default half a period). A source with no sample
there contributes its previous one with the ``stale`` status bit (counted per site in
``stale``); samples passed over are counted in ``superseded``. A merged frame waits at most
``max_wait_s`` for late sources. Output seqs count merged frames; each source's own drops are
counted by its decoder's sequence tracker, summed in :attr:`MergedSource.stats` (the stats
JSON's ``dropped``), and show as ``stale``. Site order: the sources' order.
"""

from __future__ import annotations

import select
import time
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from poseaug_stream.errors import InputError
from poseaug_stream.stream.protocol.messages import STATUS_STALE, STATUS_VALID, ImuSample
from poseaug_stream.stream.sources.base import Arrival, Source, SourceInfo, SourceStats
from poseaug_stream.stream.sync import ClockMapper


@dataclass
class _Lane:
    source: Source
    clock: ClockMapper = field(default_factory=ClockMapper)
    buf: deque = field(default_factory=deque)  # (host_time_s, sample, arrival_s)
    last: ImuSample | None = None
    newest: float = -np.inf


class MergedSource(Source):
    """One stream from single-sensor ``sources`` (see the module docstring)."""

    def __init__(self, sources: list[Source], tolerance_s: float | None = None, max_wait_s: float = 0.05,
                 name: str = "merged"):
        super().__init__()
        if len(sources) < 2:
            raise InputError(name, "sources", "merging needs at least two sources")
        for s in sources:
            if len(s.info.sites) != 1:
                raise InputError(s.info.name, "sites", f"a merged source must have one sensor, has {s.info.sites}")
        sites = tuple(s.info.sites[0] for s in sources)
        if len(set(sites)) != len(sites):
            raise InputError(name, "sites", f"each source needs its own site, got {sites}")
        rate = sources[0].info.rate_hz
        self._info = SourceInfo(name=f"merged:{name}", kind="merged", sites=sites, rate_hz=rate,
                                protocol="+".join(sorted({s.info.protocol for s in sources})), has_gyro=None)
        self.lanes = [_Lane(s) for s in sources]
        self.tolerance_s = 0.5 / rate if tolerance_s is None else float(tolerance_s)
        self.max_wait_s = float(max_wait_s)
        self.stale = dict.fromkeys(sites, 0)
        self.superseded = dict.fromkeys(sites, 0)
        self._seq = 0

    @property
    def info(self) -> SourceInfo:
        return self._info

    @property
    def stats(self) -> SourceStats:
        total = SourceStats()
        for lane in self.lanes:
            total.add(lane.source.stats)
        return total

    @property
    def exhausted(self) -> bool:
        return all(lane.source.exhausted for lane in self.lanes) and not any(lane.buf for lane in self.lanes)

    def _open(self) -> None:
        done = []
        try:
            for lane in self.lanes:
                lane.source.raw_listener = self.raw_listener
                lane.source.open()
                done.append(lane.source)
        except BaseException:
            for s in done:
                s.close()
            raise

    def _close(self) -> None:
        for lane in self.lanes:
            lane.source.close()

    def _read(self, timeout_s: float) -> list[Arrival]:
        fds = [lane.source.fileno() for lane in self.lanes]
        if timeout_s > 0 and all(isinstance(fd, int) for fd in fds):
            select.select(fds, [], [], timeout_s)
            got = self._collect(0.0)
        else:
            got = self._collect(0.0)
            if not got and timeout_s > 0:
                time.sleep(min(timeout_s, 0.001))
                got = self._collect(0.0)
        return self._merge()

    def _collect(self, timeout_s: float) -> int:
        n = 0
        for lane in self.lanes:
            for a in lane.source.read(timeout_s):
                f = a.frame
                if not isinstance(f, ImuSample) or f.num_sensors != 1:
                    continue
                t_dev = (f.time_us if f.time_us is not None else f.timestamp_us) * 1e-6
                lane.clock.update(t_dev, a.arrival_s)
                t = lane.clock.to_host(t_dev)
                lane.buf.append((t, f, a.arrival_s))
                lane.newest = max(lane.newest, t)
                n += 1
        return n

    def _merge(self) -> list[Arrival]:
        out = []
        ref = self.lanes[0]
        now = time.perf_counter()
        while ref.buf:
            t_ref, s_ref, a_ref = ref.buf[0]
            others = self.lanes[1:]
            complete = all(l.newest >= t_ref + self.tolerance_s or self._has_match(l, t_ref) for l in others)
            if not complete and now - a_ref < self.max_wait_s:
                break
            ref.buf.popleft()
            parts, arrival, missing = [s_ref], a_ref, []
            for lane, site in zip(others, self._info.sites[1:]):
                pick = self._take(lane, site, t_ref)
                if pick is None:
                    missing.append(site)
                    parts.append(None)
                else:
                    parts.append(pick[1])
                    arrival = max(arrival, pick[2])
            ref.last = s_ref
            sample = self._combine(s_ref, parts)
            if sample is not None:
                for site in missing:
                    self.stale[site] += 1
                out.append(Arrival(sample, arrival, 0))
        return out

    def _has_match(self, lane: _Lane, t: float) -> bool:
        return any(abs(tt - t) <= self.tolerance_s for tt, _, _ in lane.buf)

    def _take(self, lane: _Lane, site: str, t: float):
        best = None
        for k, item in enumerate(lane.buf):
            d = abs(item[0] - t)
            if d <= self.tolerance_s and (best is None or d < abs(lane.buf[best][0] - t)):
                best = k
        if best is None:
            # drop what is too old to match any later reference sample
            while lane.buf and lane.buf[0][0] < t - self.tolerance_s:
                lane.buf.popleft()
                self.superseded[site] += 1
            return None
        for _ in range(best):
            lane.buf.popleft()
            self.superseded[site] += 1
        item = lane.buf.popleft()
        lane.last = item[1]
        return item

    def _combine(self, ref: ImuSample, parts: list) -> ImuSample | None:
        samples = []
        for lane, p in zip(self.lanes, parts):
            if p is None:
                if lane.last is None:
                    return None  # nothing from this sensor yet: no full frame
                p = lane.last
                status = np.asarray(p.status if p.status is not None else [STATUS_VALID], np.uint8) | STATUS_STALE
                p = ImuSample(p.seq, p.timestamp_us, p.site_ids, p.quat_wxyz, p.acc_m_s2, p.gyro_rad_s, status,
                              p.time_us)
            samples.append(p)
        gyros = [s.gyro_rad_s for s in samples]
        seq = self._seq
        self._seq = (self._seq + 1) & 0xFFFF
        return ImuSample(
            seq=seq, timestamp_us=ref.timestamp_us, site_ids=np.concatenate([s.site_ids for s in samples]),
            quat_wxyz=np.concatenate([s.quat_wxyz for s in samples]),
            acc_m_s2=np.concatenate([s.acc_m_s2 for s in samples]),
            gyro_rad_s=None if any(g is None for g in gyros) else np.concatenate(gyros),
            status=np.concatenate([np.asarray(s.status if s.status is not None else [STATUS_VALID], np.uint8)
                                   for s in samples]),
            time_us=ref.time_us)
