"""The estimators: the ONNX online TransPose (a tiny exported one) and the no-network view."""

from __future__ import annotations

import numpy as np
import pytest

from poseaug_stream.body.kinematics import local_to_global
from poseaug_stream.body.rotations import axis_angle_to_matrix
from poseaug_stream.errors import InputError
from poseaug_stream.imu.sites import load_sites
from poseaug_stream.stream.inference import OnnxPoseEstimator, SensorBonePose, load_estimator, model_input
from poseaug_stream.stream.pipeline import Pipeline
from poseaug_stream.stream.sinks import CallbackSink
from poseaug_stream.stream.sources import ReplaySource
from tests.stream.live_helpers import walk_imu

pytest.importorskip("onnxruntime", reason="package missing: onnxruntime")


@pytest.fixture(scope="module")
def tiny_model(tmp_path_factory):
    torch = pytest.importorskip("torch", reason="package missing: torch")
    from poseaug_stream.mocap.model import TransPoseConfig, TransPoseNet
    from poseaug_stream.mocap.onnx_export import export_onnx

    torch.manual_seed(0)
    net = TransPoseNet(TransPoseConfig(hidden=(16, 8, 8, 8, 16), num_layers=1))
    path = tmp_path_factory.mktemp("model") / "tiny.onnx"
    export_onnx(net, path, parity_frames=20)
    return path


def test_onnx_estimator_keeps_state_between_frames_and_resets(tiny_model):
    est = OnnxPoseEstimator(tiny_model)
    x = model_input(np.tile(np.eye(3), (6, 1, 1)), np.zeros((6, 3)))
    a = est.step(x)
    b = est.step(x)
    assert a.local_rot.shape == (24, 3, 3) and a.trans.shape == (3,) and a.contact_prob.shape == (2,)
    assert not np.allclose(a.local_rot, b.local_rot)  # the LSTM state moved on
    est.reset()
    np.testing.assert_allclose(est.step(x).local_rot, a.local_rot, atol=1e-6)
    assert est.streamer.session.get_session_options().intra_op_num_threads == 1


def test_live_onnx_equals_offline_onnx_on_the_same_inputs(tiny_model):
    imu = walk_imu(2.0)
    outs = []
    Pipeline(ReplaySource.from_imu(imu, speed=0), OnnxPoseEstimator(tiny_model),
             sinks=[CallbackSink(outs.append)]).run()
    offline = OnnxPoseEstimator(tiny_model)
    ref = np.stack([offline.step(o.model_input).local_rot for o in outs])
    np.testing.assert_array_equal(np.stack([o.pose.local_rot for o in outs]), ref)


def test_sensor_bones_put_each_sensor_on_its_joint(rng):
    bones = axis_angle_to_matrix(rng.normal(size=(6, 3)))
    pose = SensorBonePose().step(model_input(bones, np.zeros((6, 3))))
    glob = local_to_global(pose.local_rot.astype(np.float64))
    for site, bone in zip(load_sites(), bones):
        np.testing.assert_allclose(glob[site.joint], bone, atol=1e-5)


def test_load_estimator(tmp_path, tiny_model):
    assert isinstance(load_estimator("none"), SensorBonePose)
    assert isinstance(load_estimator(tiny_model), OnnxPoseEstimator)
    with pytest.raises(InputError, match="no such model"):
        load_estimator(tmp_path / "missing.onnx")
    (tmp_path / "bad.onnx").write_bytes(b"nope")
    with pytest.raises(InputError):
        load_estimator(tmp_path / "bad.onnx")


def test_the_default_model_ships_with_its_licence_stated_in_card_and_help(capsys):
    from poseaug_stream.cli import main
    from poseaug_stream.stream.inference import DEFAULT_MODEL, GENERATED_ONLY_MODEL

    assert DEFAULT_MODEL.is_file() and GENERATED_ONLY_MODEL.is_file()  # the generated-only model stays available
    assert "**Licence: CC BY-NC 4.0.**" in DEFAULT_MODEL.with_suffix(".md").read_text(encoding="utf-8")
    with pytest.raises(SystemExit):
        main(["stream", "--help"])
    help_text = " ".join(capsys.readouterr().out.split())
    assert f"default models/{DEFAULT_MODEL.name}" in help_text and "CC BY-NC 4.0" in help_text
    assert f"models/{GENERATED_ONLY_MODEL.name} is trained on generated motion only" in help_text
