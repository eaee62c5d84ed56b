"""AMASS import: joint mapping, Z-up -> Y-up, errors, resampling through import_motion."""

from __future__ import annotations

import numpy as np
import pytest

from poseaug_stream.body.rotations import axis_angle_to_matrix
from poseaug_stream.body.smpl_model import load_smpl, smpl_joints
from poseaug_stream.data.amass import R_ZUP_TO_YUP, read_amass
from poseaug_stream.data.importers import import_motion
from poseaug_stream.data.motion import MotionSequence
from poseaug_stream.errors import InputError
from tests.mocks.fake_datasets import AMASS_UPRIGHT_ROOT, fake_amass_poses, write_fake_amass, write_fake_smpl


def test_r_w_is_minus_90_about_x():
    np.testing.assert_allclose(R_ZUP_TO_YUP, axis_angle_to_matrix(np.array([-np.pi / 2, 0, 0])), atol=1e-15)
    np.testing.assert_array_equal(R_ZUP_TO_YUP @ [0, 0, 1.0], [0, 1, 0])  # up stays up
    np.testing.assert_array_equal(R_ZUP_TO_YUP @ [0, 1.0, 0], [0, 0, -1])


@pytest.mark.parametrize("layout,left,right", [("smplh", 22, 37), ("smplx", 25, 40), ("smpl", 22, 23)])
def test_joint_mapping(tmp_path, layout, left, right):
    poses = fake_amass_poses(30, layout, seed=4)
    m = read_amass(write_fake_amass(tmp_path / "a_poses.npz", layout=layout, poses=poses))
    want = axis_angle_to_matrix(poses.reshape(30, -1, 3))
    np.testing.assert_allclose(m.rotations[:, 1:22], want[:, 1:22], atol=1e-15)
    np.testing.assert_allclose(m.rotations[:, 22], want[:, left], atol=1e-15)
    np.testing.assert_allclose(m.rotations[:, 23], want[:, right], atol=1e-15)
    np.testing.assert_allclose(m.rotations[:, 0], R_ZUP_TO_YUP @ want[:, 0], atol=1e-14)
    if layout == "smplh":  # the literature's slicing: poses[:, :72] with 69:72 <- 111:114
        ref = poses[:, :72].copy()
        ref[:, 69:72] = poses[:, 111:114]
        np.testing.assert_allclose(m.rotations[:, 1:], axis_angle_to_matrix(ref.reshape(30, 24, 3))[:, 1:], atol=1e-15)


def test_upright_person_stands_along_plus_y(tmp_path):
    poses = np.zeros((5, 156))
    poses[:, :3] = AMASS_UPRIGHT_ROOT  # SMPL's Y-up body carried into AMASS's Z-up world
    trans = np.tile([0.3, -0.2, 0.95], (5, 1))
    path = write_fake_amass(tmp_path / "stand_poses.npz", poses=poses, trans=trans)
    zup = MotionSequence(axis_angle_to_matrix(poses[:, :72].reshape(5, 24, 3)), trans, 120.0, gender="male")
    _, pz = zup.forward_kinematics()
    assert (pz[:, 15, 2] - pz[:, 0, 2] > 0.4).all()  # in AMASS the head is above the pelvis along +Z
    m = read_amass(path)
    np.testing.assert_allclose(m.rotations[:, 0], np.broadcast_to(np.eye(3), (5, 3, 3)), atol=1e-15)
    _, p = m.forward_kinematics()
    head_up = p[:, 15] - p[:, 0]
    assert (head_up[:, 1] > 0.4).all()
    np.testing.assert_allclose(head_up[:, [0, 2]], 0.0, atol=0.03)  # straight above, not leaning
    # the pelvis lands where R_W puts the AMASS pelvis: height = AMASS z
    np.testing.assert_allclose(p[:, 0], pz[:, 0] @ R_ZUP_TO_YUP.T, atol=1e-12)
    assert p[0, 0, 1] == pytest.approx(pz[0, 0, 2])


@pytest.mark.parametrize("layout", ["smplh", "smpl", "smplx"])
def test_joint_positions_are_the_rotated_zup_positions(tmp_path, layout):
    path = write_fake_amass(tmp_path / "walk_poses.npz", layout=layout, num_frames=50, seed=2)
    raw = np.load(path)
    m = read_amass(path)
    zup = MotionSequence(m.rotations.copy(), raw["trans"], m.fps, gender=m.gender)
    zup.rotations[:, 0] = R_ZUP_TO_YUP.T @ m.rotations[:, 0]  # undo the world rotation of the root only
    np.testing.assert_allclose(zup.rotations[:, 0], axis_angle_to_matrix(raw["poses"][:, :3]), atol=1e-14)
    glob_z, pos_z = zup.forward_kinematics()
    glob_y, pos_y = m.forward_kinematics()
    np.testing.assert_allclose(pos_y, pos_z @ R_ZUP_TO_YUP.T, atol=1e-12)
    np.testing.assert_allclose(glob_y, R_ZUP_TO_YUP @ glob_z, atol=1e-12)
    # TransPose's shortcut trans' = R_W trans misplaces the body by (I - R_W) J0
    j0 = m.skeleton().rest_joints_m[0]
    naive = MotionSequence(m.rotations, raw["trans"] @ R_ZUP_TO_YUP.T, m.fps, gender=m.gender)
    err = naive.forward_kinematics()[1] - pos_y
    np.testing.assert_allclose(err, np.broadcast_to((np.eye(3) - R_ZUP_TO_YUP) @ j0, err.shape), atol=1e-12)
    assert np.linalg.norm(err[0, 0]) > 0.2


def test_rest_joints_from_a_real_smpl_model(tmp_path):
    model = load_smpl(write_fake_smpl(tmp_path / "SMPL_MALE.pkl", num_betas=10))
    path = write_fake_amass(tmp_path / "a_poses.npz", num_frames=20)
    raw = np.load(path)
    m = read_amass(path, smpl_model=model)
    np.testing.assert_allclose(m.rest_joints_m, smpl_joints(model, raw["betas"][:10]), atol=1e-15)
    zup = MotionSequence(m.rotations.copy(), raw["trans"], m.fps, gender="male", rest_joints_m=m.rest_joints_m)
    zup.rotations[:, 0] = R_ZUP_TO_YUP.T @ m.rotations[:, 0]
    np.testing.assert_allclose(m.forward_kinematics()[1], zup.forward_kinematics()[1] @ R_ZUP_TO_YUP.T, atol=1e-12)


def test_metadata_variants(tmp_path):
    m = read_amass(write_fake_amass(tmp_path / "b_poses.npz", gender="female", gender_as_bytes=True, fps=59.94))
    assert m.gender == "female" and m.fps == pytest.approx(59.94)
    assert m.name == "b_poses" and m.source.startswith("amass:") and m.betas.shape == (16,)
    x = read_amass(write_fake_amass(tmp_path / "x_poses.npz", layout="smplx", gender="neutral"))
    assert x.gender == "neutral" and x.fps == 120.0  # from mocap_frame_rate
    s = read_amass(write_fake_amass(tmp_path / "s_poses.npz", layout="smpl"))
    assert s.betas.shape == (10,)


def test_import_motion_resamples_to_60(tmp_path):
    path = write_fake_amass(tmp_path / "c_poses.npz", num_frames=240, fps=120.0)
    native = read_amass(path)
    m = import_motion(path)
    assert m.fps == 60.0 and m.num_frames == 120
    assert np.array_equal(m.rotations, native.rotations[::2])
    assert np.array_equal(m.trans_m, native.trans_m[::2])


@pytest.mark.parametrize("kwargs,field,match", [
    (dict(drop=("poses",)), "poses", "shape.npz"),
    (dict(drop=("trans",)), "trans", "missing field"),
    (dict(drop=("betas",)), "betas", "missing field"),
    (dict(drop=("mocap_framerate",)), "mocap_framerate", "mocap_framerate or mocap_frame_rate"),
    (dict(extra={"trans": np.zeros((5, 3))}), "trans", r"\(240, 3\)"),
    (dict(extra={"poses": np.zeros((240, 100))}), "poses", "width 100"),
    (dict(extra={"poses": np.zeros((240, 52, 3))}), "poses", r"\(T, 72"),
    (dict(extra={"poses": np.zeros((0, 156)), "trans": np.zeros((0, 3))}), "poses", "no frames"),
    (dict(extra={"gender": np.array("alien")}), "gender", "alien"),
    (dict(extra={"mocap_framerate": np.array(0.0)}), "mocap_framerate", "positive"),
    (dict(extra={"betas": np.zeros((2, 10))}), "betas", r"\(B,\)"),
    (dict(extra={"poses": np.array(["a"] * 240)}), "poses", "numeric"),
])
def test_field_errors(tmp_path, kwargs, field, match):
    with pytest.raises(InputError, match=match) as err:
        read_amass(write_fake_amass(tmp_path / "e_poses.npz", **kwargs))
    assert err.value.field == field


def test_nan_fields(tmp_path):
    poses = fake_amass_poses(240)
    poses[10, 5] = np.nan
    with pytest.raises(InputError, match="NaN") as err:
        read_amass(write_fake_amass(tmp_path / "n_poses.npz", poses=poses))
    assert err.value.field == "poses"
    trans = np.zeros((240, 3))
    trans[3, 1] = np.inf
    with pytest.raises(InputError, match="NaN or Inf") as err:
        read_amass(write_fake_amass(tmp_path / "m_poses.npz", trans=trans))
    assert err.value.field == "trans"


def test_damaged_files(tmp_path):
    good = write_fake_amass(tmp_path / "g_poses.npz").read_bytes()
    for cut in (10, len(good) // 2, len(good) - 30):
        bad = tmp_path / f"t{cut}_poses.npz"
        bad.write_bytes(good[:cut])
        with pytest.raises(InputError) as err:
            read_amass(bad)
        assert err.value.source == str(bad)
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"\x00" * 100)
    with pytest.raises(InputError, match="not an .npz archive"):
        read_amass(garbage)
    with pytest.raises(InputError, match="no such file"):
        read_amass(tmp_path / "missing.npz")
    obj = tmp_path / "obj_poses.npz"
    np.savez(obj, poses=np.array([None] * 3, dtype=object), trans=np.zeros((3, 3)))
    with pytest.raises(InputError, match="pickled Python objects, which are never loaded") as err:
        read_amass(obj)  # object arrays would need pickle: refused
    assert err.value.field == "poses"
