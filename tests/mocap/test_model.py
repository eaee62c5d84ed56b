"""TransPose stages, pose/translation from their outputs, streaming state, weights files."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from poseaug_stream.body.kinematics_torch import forward_kinematics
from poseaug_stream.body.rotations import axis_angle_to_matrix
from poseaug_stream.errors import InputError
from poseaug_stream.body.joint_sets import IGNORED_JOINTS, REDUCED_JOINTS
from poseaug_stream.mocap.model import (
    STAGES, TransPoseConfig, TransPoseNet, feet_positions, initial_state, load_model, predict_sequence,
    reduced_to_local, save_model, step,
)
from poseaug_stream.mocap.onnx_export import plausible_imu
from tests.mocap.helpers import TINY_HIDDEN

EXPECTED = {"pose_s1": (72, 15), "pose_s2": (87, 69), "pose_s3": (141, 90), "tran_b1": (87, 2), "tran_b2": (141, 3)}


@pytest.mark.parametrize("variant", ["online", "offline"])
def test_every_stage_shape(variant):
    net = TransPoseNet(TransPoseConfig(variant=variant))
    for spec in STAGES:
        n_in, n_out = EXPECTED[spec.name]
        assert spec.in_features == n_in
        y, (h, c) = net.stage(spec.name)(torch.zeros(2, 7, n_in))
        assert y.shape == (2, 7, n_out)
        dirs = 2 if variant == "offline" and spec.name != "tran_b2" else 1
        assert h.shape == c.shape == (2 * dirs, 2, net.stage(spec.name).rnn.hidden_size)
    hidden = [net.stage(s.name).rnn.hidden_size for s in STAGES]
    assert hidden == [256, 64, 128, 64, 256]
    out, _ = net(torch.zeros(3, 5, 72))
    assert out.leaf.shape == (3, 5, 15) and out.full.shape == (3, 5, 69) and out.rot6d.shape == (3, 5, 90)
    assert out.contact_logit.shape == (3, 5, 2) and out.velocity.shape == (3, 5, 3)
    seq = predict_sequence(net, plausible_imu(20))
    assert seq.local_rot.shape == (20, 24, 3, 3) and seq.trans.shape == (20, 3) and seq.contact_prob.shape == (20, 2)


def test_config_validation():
    with pytest.raises(ValueError):
        TransPoseConfig(variant="bidirectional")
    with pytest.raises(ValueError):
        TransPoseConfig(hidden=(1, 2, 3))
    with pytest.raises(ValueError):
        TransPoseConfig(prob_threshold=(0.9, 0.5))
    c = TransPoseConfig(hidden=TINY_HIDDEN)
    assert TransPoseConfig.from_json(c.as_json()) == c


def _random_pose(rng, t=6):
    local = torch.tensor(axis_angle_to_matrix(rng.normal(0, 0.5, (t, 24, 3))))
    local[:, list(IGNORED_JOINTS[1:])] = torch.eye(3, dtype=local.dtype)
    return local


def test_reduced_global_rotations_back_to_local(rng):
    """The true root-relative rotations of the reduced joints give back the true local pose."""
    net = TransPoseNet().double()
    local = _random_pose(rng)
    glob, pos = forward_kinematics(local, torch.zeros(6, 3, dtype=local.dtype), net.offsets_m)
    rel = glob[:, :1].transpose(-1, -2) @ glob[:, list(REDUCED_JOINTS)]
    r6 = torch.cat([rel[..., :, 0], rel[..., :, 1]], dim=-1).flatten(-2)
    assert torch.allclose(reduced_to_local(r6, glob[:, 0]), local, atol=1e-12)
    feet = feet_positions(local, net.offsets_m)
    assert torch.allclose(feet, pos[:, [10, 11]] - pos[:, :1], atol=1e-12)


def test_frame_by_frame_equals_whole_sequence():
    """Online model: stepping with the carried state equals running the whole sequence at once."""
    torch.manual_seed(0)
    net = TransPoseNet(TransPoseConfig(hidden=TINY_HIDDEN)).eval()
    imu = plausible_imu(40)
    whole = predict_sequence(net, imu)
    state = initial_state(net)
    rots, trans = [], []
    with torch.no_grad():
        for frame in imu:
            out, new = step(net, state, torch.from_numpy(frame).unsqueeze(0))
            assert new is not state and state.started.item() in (0.0, 1.0)
            state = new
            rots.append(out.local_rot[0].numpy())
            trans.append(out.trans[0].numpy())
    np.testing.assert_allclose(np.stack(rots), whole.local_rot, atol=1e-5)
    np.testing.assert_allclose(np.stack(trans), whole.trans, atol=1e-5)
    # the state really carries: restarting mid-way gives another pose
    out, _ = step(net, initial_state(net), torch.from_numpy(imu[30]).unsqueeze(0))
    assert np.abs(out.local_rot[0].detach().numpy() - whole.local_rot[30]).max() > 1e-4


def test_offline_cannot_stream():
    with pytest.raises(ValueError):
        initial_state(TransPoseNet(TransPoseConfig(variant="offline", hidden=TINY_HIDDEN)))


def test_floor_stops_sinking():
    """Standing still with confident contacts: the gravity velocity pulls down, the floor holds."""
    torch.manual_seed(0)
    net = TransPoseNet(TransPoseConfig(hidden=TINY_HIDDEN)).eval()
    with torch.no_grad():
        for stage in ("tran_b1",):
            net.stage(stage).linear2.bias.fill_(10.0)  # contact probability ~1
            net.stage(stage).linear2.weight.zero_()
        for s in ("pose_s3",):  # identity rotations: standing straight
            net.stage(s).linear2.weight.zero_()
            net.stage(s).linear2.bias.copy_(torch.tensor([1.0, 0, 0, 0, 1.0, 0] * 15))
    x = np.zeros((50, 72), dtype=np.float32)
    x[:, 18:] = np.tile(np.eye(3).ravel(), 6)
    seq = predict_sequence(net, x)
    np.testing.assert_allclose(seq.trans[:, 1], 0.0, atol=1e-6)


def test_weights_file_roundtrip(tmp_path):
    torch.manual_seed(1)
    net = TransPoseNet(TransPoseConfig(hidden=TINY_HIDDEN))
    save_model(tmp_path / "model.pt", net, {"note": "x"})
    back, extra = load_model(tmp_path / "model.pt")
    assert extra == {"note": "x"} and back.config == net.config
    for (k, a), (_, b) in zip(net.state_dict().items(), back.state_dict().items()):
        assert torch.equal(a, b), k
    (tmp_path / "bad.pt").write_bytes(b"not a file")
    with pytest.raises(InputError):
        load_model(tmp_path / "bad.pt")
