"""Single-sensor devices merged into one six-sensor stream on the host clock."""

from __future__ import annotations

import struct
import time

import numpy as np
import pytest

from poseaug_stream.errors import InputError
from poseaug_stream.stream.protocol.messages import SENSOR_SITES, SITE_IDS, STATUS_STALE, ImuSample
from poseaug_stream.stream.sources import MergedSource, SerialSource, SerialSourceConfig
from poseaug_stream.stream.sources.base import Arrival, Source, SourceInfo, SourceStats


class ScriptedSensor(Source):
    """One sensor whose samples (device time, host arrival) are scripted; ``read`` returns those
    that have 'arrived' by the fake host clock."""

    def __init__(self, site, times_us, arrivals, skip=()):
        super().__init__()
        self._info = SourceInfo(f"fake:{site}", "serial", (site,), 60.0, "bno08x_rvc")
        self.items = [(t, a) for k, (t, a) in enumerate(zip(times_us, arrivals)) if k not in skip]
        self.site_id = SITE_IDS[site]
        self.now = 0.0
        self._i = 0

    @property
    def info(self):
        return self._info

    @property
    def stats(self):
        return SourceStats(frames=self._i)

    @property
    def exhausted(self):
        return self._i >= len(self.items)

    def _open(self):
        pass

    def _close(self):
        pass

    def _read(self, timeout_s):
        out = []
        while self._i < len(self.items) and self.items[self._i][1] <= self.now:
            t, a = self.items[self._i]
            q = np.array([[1.0, 0.0, 0.0, 0.0]])
            s = ImuSample(seq=self._i, timestamp_us=t, site_ids=np.array([self.site_id], np.uint8), quat_wxyz=q,
                          acc_m_s2=np.array([[0.0, 0.0, float(t)]]), status=np.array([1], np.uint8), time_us=t)
            out.append(Arrival(s, a))
            self._i += 1
        return out


def test_six_boards_with_own_clocks_merge_by_time(rng, monkeypatch):
    n, period = 300, 1 / 60
    sensors = []
    for k, site in enumerate(SENSOR_SITES):
        clock_offset_us = int(rng.integers(0, 10_000_000))  # each board started at another time
        host_start = 100.0 + 0.004 * k  # and its samples are taken up to 20 ms apart... in phase
        times = clock_offset_us + np.round(np.arange(n) * period * 1e6).astype(np.int64)
        arrivals = host_start + np.arange(n) * period + 0.001 + rng.exponential(0.002, n)
        sensors.append(ScriptedSensor(site, times, arrivals, skip={150} if site == "head" else ()))
    merged = MergedSource(sensors, max_wait_s=0.05)
    fake_now = [100.0]
    monkeypatch.setattr(time, "perf_counter", lambda: fake_now[0])
    out = []
    with merged:
        while fake_now[0] < 100.0 + n * period + 0.2:
            fake_now[0] += 0.005
            for s in sensors:
                s.now = fake_now[0]
            out += merged.read(0.0)
    samples = [a.frame for a in out]
    assert len(samples) == n - 1 or len(samples) == n  # the reference paces; none is lost
    assert all(list(s.site_ids) == [SITE_IDS[x] for x in SENSOR_SITES] for s in samples)
    assert [s.seq for s in samples] == list(range(len(samples)))
    # each sensor contributes the sample taken nearest in time to the reference's (the boards
    # sample 4 ms apart in turn, so from the fourth board on that is the previous index)
    idx = np.array([[round((s.acc_m_s2[j, 2] - sensors[j].items[0][0]) / (period * 1e6)) for j in range(6)]
                    for s in samples])
    taken = idx * period + 0.004 * np.arange(6)
    fresh = np.array([[not (s.status[j] & STATUS_STALE) for j in range(6)] for s in samples])
    gap = np.abs(taken - taken[:, :1])[fresh]
    assert gap.max() <= period / 2 + 0.001  # clock mapping within the transport jitter floor
    # the missing head sample was replaced by the previous one, flagged stale
    stale = [s for s in samples if s.status[4] & STATUS_STALE]
    assert merged.stale["head"] >= 1 and len(stale) == merged.stale["head"]


def _rvc(index, ax):
    body = struct.pack("<B6h3B", index, 0, 0, 0, int(ax * 1000), 0, 1000, 0, 0, 0)
    return b"\xaa\xaa" + body + bytes([sum(body) & 0xFF])


def test_real_adapters_on_loop_ports():
    pytest.importorskip("serial", reason="package missing: pyserial")
    srcs = [SerialSource(SerialSourceConfig("loop://", protocol="bno08x_rvc", site=site, rate_hz=100.0))
            for site in ("left_forearm", "right_forearm")]
    merged = MergedSource(srcs)
    got = []
    with merged:
        for i in range(20):
            for k, s in enumerate(srcs):
                s._port.write(_rvc(i, 0.1 * k))
            got += merged.read(0.01)
            time.sleep(0.01)
        end = time.monotonic() + 1
        while time.monotonic() < end and len(got) < 19:
            got += merged.read(0.01)
    assert len(got) >= 18 and merged.info.sites == ("left_forearm", "right_forearm")
    s = got[5].frame
    assert s.num_sensors == 2 and list(s.site_ids) == [0, 1]
    np.testing.assert_allclose(s.acc_m_s2[:, 0], [0.0, 0.1 * 9.80665], atol=1e-6)


def test_merge_needs_single_sensor_sources():
    with pytest.raises(InputError):
        MergedSource([ScriptedSensor("head", [0], [0.0])])
    with pytest.raises(InputError, match="own site"):
        MergedSource([ScriptedSensor("head", [0], [0.0]), ScriptedSensor("head", [0], [0.0])])
