"""Retargeting quality measures on hand-made bodies with known answers (poseaug_stream/data/bvh/quality.py)."""

from __future__ import annotations

import numpy as np
import pytest

from poseaug_stream.body.rotations import axis_angle_to_matrix
from poseaug_stream.body.skeleton import PARENTS, load_skeleton
from poseaug_stream.data.bvh.quality import (
    angle_between_vectors_deg,
    bone_error_report,
    bone_errors_of,
    structural_bone_error_deg,
    tracking_bone_error_deg,
)


def _rot(axis, deg) -> np.ndarray:
    return axis_angle_to_matrix(np.radians(deg) * np.asarray(axis, float))


def _fk(glob: np.ndarray, rest: np.ndarray) -> np.ndarray:
    """(T, 24, 3) joints of global rotations (T, 24, 3, 3) with the pelvis at the origin."""
    out = np.zeros(glob.shape[:1] + (24, 3))
    for k in range(1, 24):
        out[:, k] = out[:, PARENTS[k]] + glob[:, PARENTS[k]] @ (rest[k] - rest[PARENTS[k]])
    return out


def test_angles_and_zero_length():
    a = np.array([[1.0, 0, 0], [1.0, 0, 0], [0, 0, 0]])
    b = np.array([[0, 2.0, 0], [1.0, 1e-7, 0], [1.0, 0, 0]])
    got = angle_between_vectors_deg(a, b)
    assert got[0] == pytest.approx(90.0) and got[1] == pytest.approx(np.degrees(1e-7), rel=1e-6)
    assert np.isnan(got[2])


def test_structural_and_tracking_split_on_a_made_up_source():
    """Source left hip 10 deg off SMPL's in the base pose, then turning a further 2 deg per
    frame against the pelvis while the whole body spins about Y: structural 10 deg, tracking
    2t deg, the direction error 10 + 2t (the turns are about the same axis), lengths 1.5x."""
    skel = load_skeleton()
    rest, off = skel.rest_joints_m, skel.offsets_m
    T = 6
    spin = np.stack([_rot([0, 1, 0], 30.0 * t) for t in range(T)])
    glob = np.broadcast_to(spin[:, None], (T, 24, 3, 3)).copy()
    joints = _fk(glob, rest)
    source = joints.copy()
    axis = np.cross(off[1], [0, 0, 1.0])  # turn the hip bone in its own plane
    axis /= np.linalg.norm(axis)
    leg = [1, 4, 7, 10]  # the left leg hangs from the moved hip point unchanged
    for t in range(T):
        source[t, leg] += spin[t] @ (_rot(axis, 10.0 + 2.0 * t) @ off[1] * 1.5) - joints[t, 1]
    base_rot = np.broadcast_to(np.eye(3), (24, 3, 3))
    base_points = rest - rest[0]
    base_points[leg] += _rot(axis, 10.0) @ off[1] * 1.5 - base_points[1]
    valid = np.ones(24, bool)
    valid[0] = False
    st = structural_bone_error_deg(base_rot, base_points, off, valid)
    assert st[1] == pytest.approx(10.0, abs=1e-9) and np.nanmax(st[2:]) < 1e-9 and np.isnan(st[0])
    tr = tracking_bone_error_deg(glob, source, base_rot, base_points, valid)
    np.testing.assert_allclose(tr[:, 1], 2.0 * np.arange(T), atol=1e-6)
    assert np.nanmax(tr[:, 2:]) < 1e-9
    e = bone_errors_of(glob, joints, source, base_rot, base_points, off, valid)
    np.testing.assert_allclose(e.direction_deg[:, 1], 10.0 + 2.0 * np.arange(T), atol=1e-6)
    assert e.length_ratio[1] == pytest.approx(1.5) and e.length_ratio[4] == pytest.approx(1.0)
    labels = [f"src{k}" for k in range(24)]
    rep = bone_error_report(e, labels)
    assert rep["max_structural_err_joint"] == "left_hip" and rep["max_structural_err_deg"] == pytest.approx(10.0)
    assert rep["max_tracking_err_joint"] == "left_hip" and rep["max_tracking_err_deg"] == pytest.approx(10.0, abs=1e-4)
    hip = rep["per_joint"]["left_hip"]
    assert hip["source"] == "src1" and hip["tracking_mean_deg"] == pytest.approx(5.0, abs=1e-4)
    assert hip["max_deg"] == pytest.approx(20.0, abs=1e-4) and "pelvis" not in rep["per_joint"]
    # the left leg moved with its hip point: the leg's joints are off by that shift, others not
    shift = np.linalg.norm(source[:, 1] - joints[:, 1], axis=-1)
    assert hip["offset_max_cm"] == pytest.approx(100 * shift.max(), abs=1e-3)
    assert rep["per_joint"]["left_knee"]["offset_max_cm"] == pytest.approx(100 * shift.max(), abs=1e-3)
    assert rep["per_joint"]["right_knee"]["offset_max_cm"] == 0.0
