"""ONNX export of the online model: parity with torch, state carried by the streamer, float16."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from poseaug_stream.errors import InputError
from poseaug_stream.mocap.model import TransPoseConfig, TransPoseNet, predict_sequence
from poseaug_stream.mocap.onnx_export import (
    PARITY_TOLERANCE, OnnxPoseStreamer, check_parity, export_onnx, float16_rounded, plausible_imu, session_options,
)
from tests.mocap.helpers import TINY_HIDDEN

SMALL = (32, 16, 24, 16, 32)


@pytest.fixture(scope="module")
def net():
    torch.manual_seed(0)
    return TransPoseNet(TransPoseConfig(hidden=SMALL)).eval()


@pytest.fixture(scope="module")
def exported(net, tmp_path_factory):
    path = tmp_path_factory.mktemp("onnx") / "model.onnx"
    report = export_onnx(net, path, parity_frames=30)
    return path, report


def test_parity_with_torch(net, exported):
    path, report = exported
    assert report.parity_rot_max_abs <= PARITY_TOLERANCE and report.size_bytes == path.stat().st_size
    rot, trans = check_parity(net, path, plausible_imu(40, seed=3))
    assert rot <= PARITY_TOLERANCE and trans <= 1e-4


def test_streamer_keeps_state_and_resets(net, exported):
    path, _ = exported
    streamer = OnnxPoseStreamer(path)
    imu = plausible_imu(50, seed=1)
    whole = predict_sequence(net, imu)
    frames = [streamer.step(f) for f in imu]
    np.testing.assert_allclose(np.stack([f.local_rot for f in frames]), whole.local_rot, atol=1e-4)
    np.testing.assert_allclose(np.stack([f.trans for f in frames]), whole.trans, atol=1e-4)
    assert frames[0].local_rot.shape == (24, 3, 3) and frames[0].contact_prob.shape == (2,)
    saved = streamer.state
    after = streamer.step(imu[0])
    streamer.set_state(saved)
    np.testing.assert_array_equal(streamer.step(imu[0]).local_rot, after.local_rot)
    streamer.reset()
    np.testing.assert_allclose(streamer.step(imu[0]).local_rot, frames[0].local_rot, atol=1e-6)
    assert np.abs(after.local_rot - frames[0].local_rot).max() > 1e-5  # the state mattered
    before = streamer.state
    with pytest.raises(InputError):
        streamer.step(np.full(72, np.nan))
    for k, v in streamer.state.items():
        np.testing.assert_array_equal(v, before[k])


def test_float16_weights_keep_parity(net, exported, tmp_path):
    report = export_onnx(net, tmp_path / "half.onnx", float16=True, parity_frames=30)
    assert report.size_bytes < 0.7 * exported[1].size_bytes
    assert report.parity_rot_max_abs <= PARITY_TOLERANCE
    assert OnnxPoseStreamer(tmp_path / "half.onnx").float16_weights
    rounded = float16_rounded(net)
    for a, b in zip(rounded.parameters(), net.parameters()):
        assert torch.equal(a, a.half().float()) and (a - b).abs().max() < 1e-2


def test_offline_model_and_bad_files_are_refused(tmp_path):
    with pytest.raises(InputError):
        export_onnx(TransPoseNet(TransPoseConfig(variant="offline", hidden=TINY_HIDDEN)), tmp_path / "x.onnx")
    (tmp_path / "junk.onnx").write_bytes(b"junk")
    with pytest.raises(InputError):
        OnnxPoseStreamer(tmp_path / "junk.onnx")


def test_session_options_are_single_threaded_and_sequential():
    import onnxruntime as ort

    so = session_options()
    assert so.intra_op_num_threads == 1 and so.inter_op_num_threads == 1
    assert so.execution_mode == ort.ExecutionMode.ORT_SEQUENTIAL


def test_runtime_names_are_the_torch_free_runtime():
    """Export and live side read one definition of the runtime, the state layout and the config."""
    from poseaug_stream.mocap import model, onnx_export
    from poseaug_stream.stream import onnx_runtime, transpose_config

    for name in ("OnnxPoseStreamer", "StreamFrame", "state_names", "state_shapes", "session_options",
                 "_check_state", "_check_graph", "ONNX_FORMAT"):
        assert getattr(onnx_export, name) is getattr(onnx_runtime, name), name
    assert model.TransPoseConfig is transpose_config.TransPoseConfig and model.STAGES is transpose_config.STAGES
    assert onnx_runtime.state_names(model.TransPoseConfig())[:2] == ["h.pose_s1", "c.pose_s1"]
