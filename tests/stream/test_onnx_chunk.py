"""The chunk companion of a streaming export: same poses as frame by frame, shared state,
the floor scan, stale or hostile companions, and the pipeline's model batching."""

from __future__ import annotations

import logging

import numpy as np
import pytest

from poseaug_stream.errors import InputError
from poseaug_stream.imu.transpose_input import plausible_transpose_input
from poseaug_stream.stream.calibration import CalibrationFlow, CalibrationFlowConfig
from poseaug_stream.stream.mock.scenario import capture_session, inertial_frame, random_mounting
from poseaug_stream.stream.onnx_chunk import (
    chunk_path, companion_problem, floor_scan, load_chunk_model, run_chunk,
)
from poseaug_stream.stream.onnx_runtime import OnnxPoseStreamer
from poseaug_stream.stream.pipeline import Pipeline, PipelineConfig
from poseaug_stream.stream.sinks import CallbackSink
from poseaug_stream.stream.sources import ReplaySource
from tests.mocks.pose_estimators import ChunkingDouble, RecurrentDouble
from tests.stream.live_helpers import walk_imu

pytest.importorskip("onnxruntime", reason="package missing: onnxruntime")
torch = pytest.importorskip("torch", reason="package missing: torch (to export the test model)")

HIDDEN = (24, 12, 16, 12, 24)


def _export(folder, seed: int, name: str = "m.onnx"):
    from poseaug_stream.mocap.model import TransPoseConfig, TransPoseNet
    from poseaug_stream.mocap.onnx_export import export_chunk_onnx, export_onnx

    torch.manual_seed(seed)
    net = TransPoseNet(TransPoseConfig(hidden=HIDDEN)).eval()
    path = folder / name
    export_onnx(net, path, parity_frames=10)
    report = export_chunk_onnx(net, chunk_path(path), parity_frames=40)
    return net, path, report


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    return _export(tmp_path_factory.mktemp("chunk"), seed=0)


def test_chunk_path_and_export_parity(exported):
    _, path, report = exported
    assert chunk_path(path).name == "m.chunk.onnx" == report.path.name
    assert report.parity_rot_max_abs < 1e-4 and report.parity_trans_max_abs < 1e-4


def test_chunks_of_any_size_give_the_frame_by_frame_poses_and_share_its_state(exported):
    _, path, _ = exported
    chunk = load_chunk_model(chunk_path(path))
    x = plausible_transpose_input(150, seed=4)
    ref = OnnxPoseStreamer(path)
    want = [ref.step(f) for f in x]
    # one stream: a chunk of 40, 10 single frames through the per-frame graph, a chunk of 100
    mixed = OnnxPoseStreamer(path)
    a = run_chunk(chunk, mixed.live_state, x[:40])
    singles = [mixed.step(f) for f in x[40:50]]
    b = run_chunk(chunk, mixed.live_state, x[50:])
    rot = np.concatenate([a.local_rot, np.stack([s.local_rot for s in singles]), b.local_rot])
    trans = np.concatenate([a.trans, np.stack([s.trans for s in singles]), b.trans])
    np.testing.assert_allclose(rot, np.stack([w.local_rot for w in want]), atol=1e-5)
    np.testing.assert_allclose(trans, np.stack([w.trans for w in want]), atol=1e-5)
    np.testing.assert_allclose(b.contact_prob, np.stack([w.contact_prob for w in want[50:]]), atol=1e-5)
    assert np.abs(trans[-1] - trans[0]).max() > 1e-3  # the translation moved: the scan was exercised


def test_floor_scan_is_the_models_floor_constraint():
    from poseaug_stream.mocap.model import floor_constrained

    rng = np.random.default_rng(0)
    feet = rng.normal(0, 0.3, (50, 2, 3)).astype(np.float32)
    feet[:, :, 1] = -0.9 + rng.normal(0, 0.02, (50, 2))  # standing: the feet about the floor's height
    vel = rng.normal(0, 0.02, (50, 3)).astype(np.float32)
    vel[:, 1] -= 0.01  # sinking: the constraint has to lift it back
    floor = -0.9
    got = floor_scan(np.array([0.0, 0.0, 0.0], np.float32), feet, vel, floor)
    cur = torch.zeros(3)
    for t in range(50):
        cur = cur + floor_constrained(torch.from_numpy(vel[t]), cur, torch.from_numpy(feet[t]), torch.tensor(floor))
        np.testing.assert_allclose(got[t], cur.numpy(), atol=1e-6)
    lowest = got[:, 1] + feet[:, :, 1].min(axis=1)
    assert (lowest >= floor - 1e-5).all() and (np.abs(lowest - floor) < 1e-5).sum() > 5  # on the floor often


def test_a_bad_chunk_leaves_the_state_as_it_was(exported):
    _, path, _ = exported
    chunk = load_chunk_model(chunk_path(path))
    state = chunk.new_state()
    run_chunk(chunk, state, plausible_transpose_input(5))
    before = {k: v.copy() for k, v in state.items()}
    bad = plausible_transpose_input(5)
    bad[3, 7] = np.nan
    with pytest.raises(InputError, match="NaN"):
        run_chunk(chunk, state, bad)
    with pytest.raises(ValueError, match="72"):
        run_chunk(chunk, state, np.zeros((3, 71), np.float32))
    for k in state:
        np.testing.assert_array_equal(state[k], before[k])


def test_the_step_file_is_not_a_chunk_file_and_junk_is_refused(exported, tmp_path):
    _, path, _ = exported
    with pytest.raises(InputError, match="poseaug.format"):
        load_chunk_model(path)
    junk = tmp_path / "x.chunk.onnx"
    junk.write_bytes(b"\x00garbage" * 20)
    with pytest.raises(InputError, match="x.chunk.onnx"):
        load_chunk_model(junk)


def test_estimator_uses_its_companion_and_ignores_a_stale_one(exported, tmp_path, caplog):
    from poseaug_stream.stream.inference import OnnxPoseEstimator

    _, path, _ = exported
    x = plausible_transpose_input(30, seed=2)
    ref = OnnxPoseEstimator(path)
    want = np.stack([ref.step(f).local_rot for f in x])
    est = OnnxPoseEstimator(path)
    got = est.step_many(x)
    assert est._chunk_model() is not None
    np.testing.assert_allclose(np.stack([p.local_rot for p in got]), want, atol=1e-5)
    # a companion from other weights beside the model: logged, not used, the same poses
    _, other, _ = _export(tmp_path, seed=1, name="other.onnx")
    stale = tmp_path / "m.onnx"
    stale.write_bytes(path.read_bytes())
    chunk_path(stale).write_bytes(chunk_path(other).read_bytes())
    assert "differ" in companion_problem(load_chunk_model(chunk_path(stale)), OnnxPoseEstimator(stale).streamer.model)
    with caplog.at_level(logging.WARNING):
        est = OnnxPoseEstimator(stale)
        got = est.step_many(x)
    assert est._chunk_model() is None and "not using the chunk model" in caplog.text
    np.testing.assert_allclose(np.stack([p.local_rot for p in got]), want, atol=1e-6)


def _poses(source, estimator, **kw):
    outs = []
    pipe = Pipeline(source, estimator, sinks=[CallbackSink(outs.append)], **kw)
    pipe.run()
    return pipe, outs


def test_pipeline_model_batch_gives_the_same_outputs_in_order_with_gaps():
    imu = walk_imu(4.0)
    from poseaug_stream.stream.protocol import encode_imu_sequence

    wire = encode_imu_sequence(imu)
    size = len(wire) // imu.num_frames
    frames = [wire[i:i + size] for i in range(0, len(wire), size)]
    wire = b"".join(f for i, f in enumerate(frames) if i not in {30, 31, 100})  # filled gaps
    p1, a = _poses(ReplaySource(wire, speed=0, batch=64), RecurrentDouble())
    est = ChunkingDouble()
    p2, b = _poses(ReplaySource(wire, speed=0, batch=64), est, config=PipelineConfig(model_batch=50))
    assert len(a) == len(b) == imu.num_frames
    assert [o.device_time_us for o in a] == [o.device_time_us for o in b] and sum(o.filled for o in b) == 3
    np.testing.assert_allclose(np.stack([o.pose.local_rot for o in b]), np.stack([o.pose.local_rot for o in a]),
                               atol=1e-6)
    assert max(est.chunks) == 50 and sum(est.chunks) == imu.num_frames and len(est.chunks) >= imu.num_frames // 64
    s1, s2 = p1.stats_json(), p2.stats_json()
    assert s1["poses"] == s2["poses"] == imu.num_frames and s2["latency_ms"]["total"]["count"] == s1["frames"]


def test_pipeline_model_batch_steps_frames_before_a_calibration_reset():
    from poseaug_stream.data.procedural import generate_motion

    session = capture_session([generate_motion("walk", seconds=2, seed=3)], random_mounting(2),
                              inertial_frame(80.0, "z"), seed=1)
    runs = []
    for est, batch in ((RecurrentDouble(), 1), (ChunkingDouble(), 256)):
        flow = CalibrationFlow(CalibrationFlowConfig())
        _, outs = _poses(ReplaySource.from_imu(session.imu, speed=0, batch=256), est, flow=flow,
                         config=PipelineConfig(model_batch=batch))
        runs.append((est, outs))
    (a_est, a), (b_est, b) = runs
    assert a_est.resets == b_est.resets == 1 and len(a) == len(b) > 0
    np.testing.assert_allclose(np.stack([o.pose.local_rot for o in b]), np.stack([o.pose.local_rot for o in a]),
                               atol=1e-6)
    assert PipelineConfig().model_batch == 1
    with pytest.raises(ValueError, match="model_batch"):
        PipelineConfig(model_batch=0)
