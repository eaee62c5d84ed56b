"""The live loop in-process (replay source, no pty): equality with offline, gaps, sites, state."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from poseaug_stream.errors import NotConnectedError
from poseaug_stream.imu.transpose_input import imu_transpose_input
from poseaug_stream.stream.calibration import CalibrationFlow, CalibrationFlowConfig, angle_deg
from poseaug_stream.stream.mock.scenario import capture_session, inertial_frame, random_mounting
from poseaug_stream.stream.pipeline import Pipeline, PipelineConfig
from poseaug_stream.stream.protocol import decode_capture, encode_imu_sequence
from poseaug_stream.stream.sinks import CallbackSink, QueueSink
from poseaug_stream.stream.sinks.base import Sink
from poseaug_stream.stream.sources import ReplaySource
from tests.mocks.pose_estimators import RecurrentDouble, run_offline
from tests.stream.live_helpers import walk_imu

STATS_KEYS = {"frames", "dropped", "crc_errors", "latency_p50_ms", "latency_p99_ms", "reconnects"}


def _run(source, estimator=None, **kw):
    outs = []
    pipe = Pipeline(source, estimator, sinks=[CallbackSink(outs.append)], **kw)
    pipe.run()
    return pipe, outs


def _wire_frames(imu, start_seq=0):
    wire = encode_imu_sequence(imu, start_seq=start_seq)
    size = len(wire) // imu.num_frames
    return [wire[i:i + size] for i in range(0, len(wire), size)]


def test_live_path_equals_offline_model_on_the_same_data():
    imu = walk_imu(3.0)
    wire = encode_imu_sequence(imu)
    pipe, outs = _run(ReplaySource(wire, speed=0), RecurrentDouble())
    received = decode_capture(wire).to_imu_sequence(fps=imu.fps)
    offline = run_offline(RecurrentDouble(), imu_transpose_input(received))
    live = np.stack([o.pose.local_rot for o in outs])
    assert len(outs) == imu.num_frames and not any(o.filled for o in outs)
    np.testing.assert_allclose(live, offline, atol=1e-6)
    np.testing.assert_allclose(np.stack([o.model_input for o in outs]), imu_transpose_input(received), atol=1e-6)
    stats = pipe.stats_json()
    assert STATS_KEYS <= set(stats) and stats["frames"] == imu.num_frames and stats["dropped"] == 0
    assert stats["latency_p99_ms"] is not None and [o.seq for o in outs] == list(range(imu.num_frames))


@pytest.mark.parametrize("policy", ["interpolate", "hold"])
def test_gaps_are_counted_and_filled(policy):
    imu = walk_imu(3.0)
    frames = _wire_frames(imu)
    lost = {20, 21, 22, 50, 90}
    wire = b"".join(f for i, f in enumerate(frames) if i not in lost)
    pipe, outs = _run(ReplaySource(wire, speed=0), RecurrentDouble(), config=PipelineConfig(gap_policy=policy))
    stats = pipe.stats_json()
    assert stats["dropped"] == len(lost) and stats["seq_gaps"] == 3 and stats["filled"] == len(lost)
    assert stats["frames"] + stats["dropped"] == imu.num_frames
    assert len(outs) == imu.num_frames  # one output per frame time, filled or not
    filled = [o for o in outs if o.filled]
    assert sorted(round(o.device_time_us * imu.fps / 1e6) for o in filled) == sorted(lost)
    assert all(o.seq == -1 for o in filled)
    times = [o.device_time_us for o in outs]
    assert all(b > a for a, b in zip(times, times[1:]))
    # the filled orientation vs the one that was lost
    truth = {round(o.device_time_us * imu.fps / 1e6): o for o in _run(ReplaySource(b"".join(frames), speed=0))[1]}
    err = [angle_deg(o.bone_ori, truth[round(o.device_time_us * imu.fps / 1e6)].bone_ori).max() for o in filled]
    if policy == "interpolate":
        assert max(err) < 3.0
    else:
        prev = {round(o.device_time_us * imu.fps / 1e6): o for o in outs}
        for o in filled:
            i = round(o.device_time_us * imu.fps / 1e6)
            j = max(k for k in prev if k < i and not prev[k].filled)
            np.testing.assert_array_equal(o.sample.quat_wxyz, prev[j].sample.quat_wxyz)


def test_long_gaps_are_not_filled():
    imu = walk_imu(3.0)
    frames = _wire_frames(imu)
    wire = b"".join(f for i, f in enumerate(frames) if not 40 <= i < 100)
    pipe, outs = _run(ReplaySource(wire, speed=0), RecurrentDouble(), config=PipelineConfig(max_fill=30))
    s = pipe.stats_json()
    assert s["dropped"] == 60 and s["filled"] == 0 and s["unfilled_gaps"] == 1 and len(outs) == imu.num_frames - 60


def test_sensors_in_another_order_are_put_in_site_order():
    imu = walk_imu(1.0)
    from dataclasses import replace

    order = [5, 3, 1, 0, 2, 4]
    shuffled = replace(imu, ori=imu.ori[:, order], acc_m_s2=imu.acc_m_s2[:, order],
                       gyro_rad_s=imu.gyro_rad_s[:, order], sites=tuple(imu.sites[i] for i in order))
    _, a = _run(ReplaySource.from_imu(imu, speed=0), RecurrentDouble())
    _, b = _run(ReplaySource.from_imu(shuffled, speed=0, sites=imu.sites), RecurrentDouble())
    np.testing.assert_allclose(np.stack([o.pose.local_rot for o in a]), np.stack([o.pose.local_rot for o in b]))
    assert list(b[0].sample.site_ids) == [0, 1, 2, 3, 4, 5]


def test_guided_calibration_runs_first_then_the_model_starts_fresh():
    from poseaug_stream.data.procedural import generate_motion

    session = capture_session([generate_motion("walk", seconds=2, seed=3)], random_mounting(2),
                              inertial_frame(80.0, "z"), seed=1)
    est = RecurrentDouble()
    got = []
    flow = CalibrationFlow(CalibrationFlowConfig())
    pipe, outs = _run(ReplaySource.from_imu(session.imu, speed=0), est, flow=flow, on_calibrated=got.append)
    assert len(got) == 1 and est.resets == 1 and pipe.calibration is got[0]
    first = round(outs[0].device_time_us * session.imu.fps / 1e6)
    assert 12 * 60 <= first <= session.segment("tpose")[1]  # after countdowns + captures of both steps
    assert len(outs) == session.imu.num_frames - first and est.steps == len(outs)
    assert angle_deg(pipe.calibration.r_sb, session.true_r_sb).max() < 1.0
    a = session.segments[-1][1]
    idx = [round(o.device_time_us * session.imu.fps / 1e6) for o in outs]
    bone = np.stack([o.bone_ori for o in outs])
    assert np.median(angle_deg(bone, session.ideal_bone_ori[idx])) < 1.0
    assert pipe.stats_json()["frames"] == session.imu.num_frames and a > 0


def test_heading_reset_from_another_thread():
    imu = walk_imu(2.0)
    outs = []
    pipe = Pipeline(ReplaySource.from_imu(imu, speed=0), RecurrentDouble(), sinks=[CallbackSink(outs.append)])
    pipe.request_heading_reset()
    pipe.run()
    from poseaug_stream.stream.calibration import heading_of

    assert pipe.stats.heading_resets == 1 and "heading_reset" in pipe.calibration.method
    assert abs(heading_of(outs[0].bone_ori[5])) < 1e-6


class _FlakySink(Sink):
    name = "flaky"

    def __init__(self):
        super().__init__()
        self.n = 0

    def _write(self, out):
        self.n += 1
        if self.n % 3 == 0:
            raise OSError("network unreachable")


def test_sink_errors_are_counted_not_fatal():
    imu = walk_imu(1.0)
    flaky = _FlakySink()
    pipe = Pipeline(ReplaySource.from_imu(imu, speed=0), None, sinks=[flaky])
    pipe.run()
    assert pipe.stats.sink_errors == {"flaky": imu.num_frames // 3} and pipe.stats.poses == imu.num_frames


def test_lifecycle_errors_and_queue_sink():
    imu = walk_imu(1.0)
    src = ReplaySource.from_imu(imu, speed=0)
    with pytest.raises(NotConnectedError):
        src.read()
    q = QueueSink()
    with pytest.raises(NotConnectedError):
        q.write(object())
    pipe = Pipeline(src, RecurrentDouble(), sinks=[q])
    got = []
    reader = threading.Thread(target=lambda: got.extend(q))
    reader.start()
    pipe.run()
    reader.join(5)
    assert len(got) == imu.num_frames and not src.is_open and not q.is_open


def test_realtime_replay_paces_frames():
    import time

    imu = walk_imu(1.0)
    t0 = time.perf_counter()
    pipe, outs = _run(ReplaySource.from_imu(imu, speed=4.0), RecurrentDouble())
    assert time.perf_counter() - t0 >= (imu.num_frames - 1) / imu.fps / 4 * 0.9
    assert abs(pipe.stats.rate_hz() - 240.0) < 40.0


def test_fewer_than_six_sensors_stream_without_a_model():
    from dataclasses import replace

    from poseaug_stream.errors import InputError

    imu = walk_imu(1.0)
    two = replace(imu, ori=imu.ori[:, [4, 5]], acc_m_s2=imu.acc_m_s2[:, [4, 5]], gyro_rad_s=imu.gyro_rad_s[:, [4, 5]],
                  sites=("head", "pelvis"))
    with pytest.raises(InputError, match="six sites"):
        Pipeline(ReplaySource.from_imu(two, speed=0), RecurrentDouble())
    pipe, outs = _run(ReplaySource.from_imu(two, speed=0), None)
    assert len(outs) == imu.num_frames and outs[0].pose is None and outs[0].bone_ori.shape == (2, 3, 3)
