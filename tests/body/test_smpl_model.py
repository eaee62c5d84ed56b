"""SMPL model loading (pkl through the restricted unpickler, npz) and linear blend skinning."""

from __future__ import annotations

import dataclasses
import sys

import numpy as np
import pytest
import scipy.sparse as sp

from poseaug_stream.body.kinematics import forward_kinematics
from poseaug_stream.body.rotations import axis_angle_to_matrix
from poseaug_stream.body.skeleton import PARENTS, load_skeleton
from poseaug_stream.body.smpl_model import SMPLModel, load_smpl, smpl_joints, smpl_vertices
from poseaug_stream.errors import InputError
from tests.mocks.fake_datasets import Py2Object, fake_smpl_arrays, write_fake_smpl

STYLES = [("py2", "pkl"), ("py3", "pkl"), ("npz", "npz")]


@pytest.fixture(scope="module")
def model(tmp_path_factory) -> SMPLModel:
    return load_smpl(write_fake_smpl(tmp_path_factory.mktemp("smpl") / "SMPL_NEUTRAL.pkl"))


def _descendants(j: int) -> set[int]:
    out = {j}
    for k in range(24):
        if PARENTS[k] in out:
            out.add(k)
    return out


def _naive_lbs(m: SMPLModel, rot: np.ndarray, trans: np.ndarray, betas: np.ndarray) -> np.ndarray:
    """One frame, vertex by vertex, transforms by explicit 4x4 chains (the textbook form)."""
    v_shaped = m.v_template + np.tensordot(m.shapedirs, betas, axes=([2], [0]))
    j = np.asarray(m.J_regressor @ v_shaped)
    feat = np.concatenate([(rot[k] - np.eye(3)).ravel() for k in range(1, 24)])
    v_posed = v_shaped + np.tensordot(m.posedirs, feat, axes=([2], [0]))
    world = []
    for k in range(24):
        local = np.eye(4)
        local[:3, :3] = rot[k]
        local[:3, 3] = j[k] - (j[PARENTS[k]] if k else 0)
        world.append(local if k == 0 else world[PARENTS[k]] @ local)
    out = np.zeros_like(v_posed)
    for v in range(len(v_posed)):
        acc = np.zeros((4, 4))
        for k in range(24):
            unrest = np.eye(4)
            unrest[:3, 3] = -j[k]
            acc += m.weights[v, k] * world[k] @ unrest
        out[v] = (acc @ np.append(v_posed[v], 1.0))[:3] + trans
    return out


@pytest.mark.parametrize("style,ext", STYLES)
def test_load_all_styles(tmp_path, style, ext):
    path = write_fake_smpl(tmp_path / f"basicModel_f_lbs_10_207_0_v1.0.0.{ext}", style=style)
    assert "chumpy" not in sys.modules and "chumpy.ch" not in sys.modules  # the fake module was removed
    m = load_smpl(path)
    ref = fake_smpl_arrays()
    for key, got in (("v_template", m.v_template), ("shapedirs", m.shapedirs), ("posedirs", m.posedirs),
                     ("weights", m.weights)):
        assert got.dtype == np.float64 and np.array_equal(got, ref[key]), key
    assert m.faces.dtype == np.int64 and np.array_equal(m.faces, ref["f"])
    assert sp.issparse(m.J_regressor) == (ext == "pkl")
    jreg = m.J_regressor.toarray() if sp.issparse(m.J_regressor) else m.J_regressor
    assert np.array_equal(jreg, ref["J_regressor"].toarray())
    assert m.parents == PARENTS and m.gender == "female" and m.num_betas == 10 and m.num_vertices == 50


@pytest.mark.parametrize("name,gender", [("SMPL_MALE.pkl", "male"), ("SMPL_FEMALE.pkl", "female"),
                                         ("basicmodel_m_lbs_10_207_0_v1.1.0.pkl", "male"),
                                         ("basicModel_neutral_lbs_10_207_0_v1.0.0.pkl", "neutral"),
                                         ("model.pkl", "neutral")])
def test_gender_from_file_name(tmp_path, name, gender):
    path = write_fake_smpl(tmp_path / name)
    assert load_smpl(path).gender == gender
    assert load_smpl(path, gender="female").gender == "female"


def test_model_is_immutable(model):
    with pytest.raises(dataclasses.FrozenInstanceError):
        model.gender = "male"  # type: ignore[misc]
    with pytest.raises(ValueError):
        model.v_template[0, 0] = 1.0


def test_zero_pose_is_template_plus_shape_offsets(model, rng):
    betas = rng.normal(0, 1, 10)
    trans = np.array([[0.1, -0.2, 0.3]])
    v = smpl_vertices(model, np.broadcast_to(np.eye(3), (1, 24, 3, 3)), trans, betas)
    want = model.v_template + model.shapedirs @ betas + trans
    np.testing.assert_allclose(v[0], want, atol=1e-14)
    # joints = J_regressor @ vertices of the rest pose
    np.testing.assert_allclose(smpl_joints(model, betas), model.J_regressor @ (v[0] - trans), atol=1e-14)
    np.testing.assert_allclose(smpl_joints(model), load_skeleton().rest_joints_m, atol=1e-15)


def test_betas_are_cut_or_padded(model, rng):
    b16 = rng.normal(0, 1, 16)
    np.testing.assert_array_equal(smpl_joints(model, b16), smpl_joints(model, b16[:10]))
    np.testing.assert_array_equal(smpl_joints(model, b16[:4]), smpl_joints(model, np.r_[b16[:4], np.zeros(6)]))


def test_rotated_elbow_moves_its_vertices(model, rng):
    betas = rng.normal(0, 1, 10)
    rot = np.broadcast_to(np.eye(3), (1, 24, 3, 3)).copy()
    r = axis_angle_to_matrix(np.array([0.0, np.pi / 2, 0.0]))
    rot[0, 18] = r  # left elbow
    v = smpl_vertices(model, rot, np.zeros((1, 3)), betas)[0]
    v_shaped = model.v_template + model.shapedirs @ betas
    j = smpl_joints(model, betas)
    feat = np.zeros(207)
    feat[(18 - 1) * 9:(18 - 1) * 9 + 9] = (r - np.eye(3)).ravel()
    v_posed = v_shaped + model.posedirs @ feat
    moved = sorted(_descendants(18))  # elbow, wrist, hand
    assert moved == [18, 20, 22]
    for k in range(24):
        for vi in (2 * k, 2 * k + 1):  # vertices skinned 100 % to joint k
            want = r @ (v_posed[vi] - j[18]) + j[18] if k in moved else v_posed[vi]
            np.testing.assert_allclose(v[vi], want, atol=1e-14)
    # a vertex on the forearm a quarter turn about Y: its offset from the elbow goes x -> -z
    off = v_posed[36] - j[18]
    np.testing.assert_allclose(v[36] - j[18], [off[2], off[1], -off[0]], atol=1e-14)


def test_skinning_agrees_with_forward_kinematics(model, rng):
    """Without pose blend shapes, the two vertices skinned to joint j average to FK's joint j."""
    flat = dataclasses.replace(model, posedirs=np.zeros_like(model.posedirs))
    betas = rng.normal(0, 1, 10)
    rot = axis_angle_to_matrix(rng.normal(0, 0.6, (7, 24, 3)))
    trans = rng.normal(0, 1, (7, 3))
    v = smpl_vertices(flat, rot, trans, betas)
    glob, pos = forward_kinematics(rot, trans, model.skeleton(betas))
    np.testing.assert_allclose((v[:, 0:48:2] + v[:, 1:48:2]) / 2, pos, atol=1e-13)
    np.testing.assert_allclose(model.skeleton(betas).rest_joints_m, smpl_joints(model, betas))
    assert model.skeleton(betas).gender == "neutral"


def test_batched_matches_naive(model, rng):
    betas = rng.normal(0, 1, 10)
    rot = axis_angle_to_matrix(rng.normal(0, 0.5, (70, 24, 3)))  # more frames than one chunk
    trans = rng.normal(0, 1, (70, 3))
    v = smpl_vertices(model, rot, trans, betas)
    assert v.shape == (70, 50, 3)
    for f in (0, 63, 64, 69):
        np.testing.assert_allclose(v[f], _naive_lbs(model, rot[f], trans[f], betas), atol=1e-12)
    v32 = smpl_vertices(model, rot.astype(np.float32), trans.astype(np.float32), betas.astype(np.float32))
    np.testing.assert_allclose(v32, v, atol=1e-5)


def test_shape_errors(model):
    with pytest.raises(ValueError, match="local_rot"):
        smpl_vertices(model, np.zeros((2, 23, 3, 3)), np.zeros((2, 3)))
    with pytest.raises(ValueError, match="trans"):
        smpl_vertices(model, np.zeros((2, 24, 3, 3)), np.zeros((3, 3)))


@pytest.mark.parametrize("kwargs,field,match", [
    (dict(drop=("v_template",)), "v_template", "missing field"),
    (dict(drop=("J_regressor",)), "J_regressor", "missing field"),
    (dict(overrides={"kintree_table": np.zeros((2, 52), np.int64)}), "kintree_table", "SMPL-H/X"),
    (dict(overrides={"shapedirs": Py2Object("chumpy.ch_ops", "multiply", {"a": np.ones(3), "b": np.ones(3)})}),
     "shapedirs", "chumpy expression"),
    (dict(overrides={"v_template": np.full((50, 3), np.nan)}), "v_template", "NaN"),
    (dict(overrides={"f": np.zeros((4, 3))}), "f", "integer"),
])
def test_load_errors(tmp_path, kwargs, field, match):
    with pytest.raises(InputError, match=match) as err:
        load_smpl(write_fake_smpl(tmp_path / "SMPL_MALE.pkl", **kwargs))
    assert err.value.field == field


def test_load_errors_without_field(tmp_path):
    path = write_fake_smpl(tmp_path / "SMPL_MALE.pkl", overrides={"weights": np.zeros((50, 23))})
    with pytest.raises(InputError, match=r"weights must be \(50, 24\)"):
        load_smpl(path)
    evil = tmp_path / "evil.pkl"
    evil.write_bytes(b"\x80\x02cposix\nsystem\nX\x04\x00\x00\x00trueq\x00\x85R.")
    with pytest.raises(InputError, match="forbidden global posix.system"):
        load_smpl(evil)
    garbage = tmp_path / "g.npz"
    garbage.write_bytes(b"PK\x03\x04 broken")
    with pytest.raises(InputError, match="not a readable .npz"):
        load_smpl(garbage)
    with pytest.raises(InputError, match="no such file"):
        load_smpl(tmp_path / "none.pkl")


def test_npz_with_a_pickled_regressor_is_refused_clearly(tmp_path):
    ref = fake_smpl_arrays()
    arrays = {k: (v.toarray() if sp.issparse(v) else np.asarray(v)) for k, v in ref.items()}
    arrays["J_regressor"] = np.array(ref["J_regressor"], dtype=object)  # a sparse matrix inside an object array
    path = tmp_path / "SMPL_MALE.npz"
    np.savez(path, **arrays)
    with pytest.raises(InputError, match="pickled Python objects, which are never loaded") as err:
        load_smpl(path)
    assert err.value.field == "J_regressor"
