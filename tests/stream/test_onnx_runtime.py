"""The torch-free ONNX runtime: one loaded model, a state per stream, ``step(model, state, frame)``."""

from __future__ import annotations

import numpy as np
import pytest

from poseaug_stream.errors import InputError
from poseaug_stream.stream.inference import GENERATED_ONLY_MODEL, model_input
from poseaug_stream.stream.onnx_runtime import OnnxPoseStreamer, load_model, new_state, state_shapes, step
from tests.stream.live_helpers import walk_imu

pytest.importorskip("onnxruntime", reason="package missing: onnxruntime")
if not GENERATED_ONLY_MODEL.is_file():
    pytest.skip(f"shipped model missing: {GENERATED_ONLY_MODEL.name}", allow_module_level=True)


@pytest.fixture(scope="module")
def frames():
    from poseaug_stream.imu.frames import sensor_specific_force_to_global_free_acc

    imu = walk_imu(1.0)
    acc = sensor_specific_force_to_global_free_acc(imu.acc_m_s2, imu.ori)
    # bone orientations as the sensors' (identity mounting): enough for a stream that moves
    return [model_input(imu.ori[i], acc[i]) for i in range(30)]


@pytest.fixture(scope="module")
def model():
    return load_model(GENERATED_ONLY_MODEL)


def test_model_declares_its_config_and_state_layout(model):
    assert model.config.variant == "online" and model.config.hidden == (256, 64, 128, 64, 256)
    assert dict(model.shapes) == state_shapes(model.config)
    assert model.shapes["h.pose_s1"] == (2, 1, 256) and model.shapes["trans"] == (1, 3)
    assert len(model.shapes) == 13  # h and c of five stages, last feet, translation, started


def test_two_streams_share_one_model_and_do_not_mix(model, frames):
    alone = OnnxPoseStreamer(GENERATED_ONLY_MODEL)
    want = [alone.step(f) for f in frames]
    a, b = new_state(model), new_state(model)
    got_a, got_b = [], []
    for i, f in enumerate(frames):  # interleaved; b runs the stream reversed
        out, a = step(model, a, f)
        got_a.append(out)
        out, b = step(model, b, frames[-1 - i])
        got_b.append(out)
    for w, g in zip(want, got_a):
        np.testing.assert_array_equal(g.local_rot, w.local_rot)
        np.testing.assert_array_equal(g.trans, w.trans)
    assert not np.allclose(got_b[-1].local_rot, want[-1].local_rot, atol=1e-3)
    assert float(np.abs(got_a[-1].trans).max()) > 0  # translation accumulated in the state
    # a streamer over the already loaded model shares its session and starts where a fresh one does
    shared = OnnxPoseStreamer(model)
    assert shared.session is model.session and shared.config == model.config
    np.testing.assert_array_equal(shared.step(frames[0]).local_rot, want[0].local_rot)


def test_state_of_another_model_and_bad_frames_are_refused(model, frames):
    other = load_model(GENERATED_ONLY_MODEL)
    state = new_state(other)
    with pytest.raises(ValueError, match="another model"):
        step(model, state, frames[0])
    state = new_state(model)
    _, state = step(model, state, frames[0])
    before = state.snapshot()
    with pytest.raises(InputError, match="NaN or Inf"):
        step(model, state, np.full(72, np.inf, np.float32))
    for k, v in state.snapshot().items():
        np.testing.assert_array_equal(v, before[k])
    state.reset()
    assert all(not v.any() for v in state.snapshot().values())
