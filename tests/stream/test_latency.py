"""Per-stage latency of the live loop (issue 19): histograms, the stamp ring, the stats-json block.

No timing is asserted: only that every stage is there, counted once per frame that produced
poses, and that the stages add up to the total.
"""

from __future__ import annotations

import os
import threading

import numpy as np
import pytest

from poseaug_stream.stream.latency import STAGES, LatencyHistogram, StageLatency
from poseaug_stream.stream.pipeline import Pipeline
from poseaug_stream.stream.protocol import encode_imu_sequence
from poseaug_stream.stream.sinks import CallbackSink
from poseaug_stream.stream.sources import ReconnectPolicy, ReplaySource, SerialSource, SerialSourceConfig
from tests.mocks.pose_estimators import RecurrentDouble
from tests.stream.live_helpers import walk_imu


def test_add_many_bins_exactly_like_add():
    rng = np.random.default_rng(0)
    x = np.concatenate([10 ** rng.uniform(-7, 2.5, 3000), [0.0, -1e-3, 1e-6, 1e-3, 250.0]])
    one, many = LatencyHistogram(), LatencyHistogram()
    for v in x:
        one.add(float(v))
    many.add_many(x[:1000])
    many.add_many(x[1000:])
    np.testing.assert_array_equal(one.counts, many.counts)
    np.testing.assert_array_equal(one.recent, many.recent)
    assert one.count == many.count == len(x) and one.max == many.max == x.max()
    assert one.total == pytest.approx(many.total, rel=1e-12)
    assert one.percentile(50) == many.percentile(50) and one.percentile(99) == many.percentile(99)


def test_stage_ring_folds_when_full_and_on_read():
    lat = StageLatency(capacity=4)
    for k in range(10):  # stages of 1, 2, 3, 4, 5 ms, total 15 ms
        t = 100.0 + k
        lat.stamp(t, t + 0.001, t + 0.003, t + 0.006, t + 0.010, t + 0.015)
    assert lat.count == 10 and lat.total.count == 8  # two folds so far, two rows in the ring
    out = lat.as_json()
    assert lat.total.count == 10 and set(out) == {"total", *STAGES}
    for i, name in enumerate(STAGES):
        assert out[name]["count"] == 10
        assert out[name]["p50_ms"] == pytest.approx(i + 1.0, rel=0.025)
        assert out[name]["mean_ms"] == pytest.approx(i + 1.0, rel=1e-6)
    assert out["total"]["max_ms"] == pytest.approx(15.0, rel=1e-6)


def _check_block(stats: dict, frames: int) -> None:
    block = stats["latency_ms"]
    assert set(block) == {"total", *STAGES}
    assert all(block[k]["count"] == frames for k in block)
    assert block["total"]["count"] == stats["latency_frames"]
    total = block["total"]
    assert stats["latency_p50_ms"] == total["p50_ms"] and stats["latency_p99_ms"] == total["p99_ms"]
    # contiguous stages: their means add up to the total's; none is longer than the longest total
    assert sum(block[k]["mean_ms"] for k in STAGES) == pytest.approx(total["mean_ms"], abs=2e-3)
    assert all(block[k]["max_ms"] <= total["max_ms"] + 1e-4 for k in STAGES)
    assert all(block[k]["p50_ms"] <= block[k]["p99_ms"] <= block[k]["max_ms"] * 1.03 + 2e-3 for k in block)


def test_stats_json_has_every_stage_counted_once_per_frame():
    imu = walk_imu(2.0)
    pipe = Pipeline(ReplaySource(encode_imu_sequence(imu), speed=0), RecurrentDouble(), sinks=[CallbackSink(lambda out: None)])
    pipe.run()
    stats = pipe.stats_json()
    assert stats["frames"] == stats["poses"] == imu.num_frames
    _check_block(stats, imu.num_frames)
    assert stats["latency_ms"]["decode"]["max_ms"] == 0.0  # a replay is decoded before it is released


def test_a_gap_fill_is_one_frame_of_the_breakdown_with_every_model_step_in_infer():
    imu = walk_imu(2.0)
    wire = encode_imu_sequence(imu)
    size = len(wire) // imu.num_frames
    kept = b"".join(wire[i * size:(i + 1) * size] for i in range(imu.num_frames) if i not in (30, 31, 32))
    est = RecurrentDouble()
    pipe = Pipeline(ReplaySource(kept, speed=0), est)
    pipe.run()
    stats = pipe.stats_json()
    assert stats["filled"] == 3 and stats["poses"] == imu.num_frames == est.steps
    _check_block(stats, imu.num_frames - 3)  # frames received, not poses


def test_a_serial_link_stamps_its_decode_stage():
    pytest.importorskip("serial", reason="package missing: pyserial")
    from tests.stream.test_hostile_device import imu_frame

    master, slave = os.openpty()
    name = os.ttyname(slave)
    os.close(slave)
    src = SerialSource(SerialSourceConfig(name, start_streaming=False, reconnect=ReconnectPolicy(0.05, 0.1)))
    pipe = Pipeline(src, None)
    threading.Timer(0.2, lambda: [os.write(master, imu_frame(i)) for i in range(6)]).start()
    threading.Timer(0.6, os.close, (master,)).start()
    pipe.run(seconds=0.9)
    stats = pipe.stats_json()
    assert stats["frames"] == 6
    _check_block(stats, 6)
    assert stats["latency_ms"]["decode"]["max_ms"] > 0.0 and stats["latency_ms"]["infer"]["max_ms"] == 0.0
