"""Rotation conversions: round trips, numpy vs torch vs a naive reference, float32 and float64."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from poseaug_stream.body import rotations as R
from poseaug_stream.body import rotations_torch as RT


def naive_rodrigues(aa: np.ndarray) -> np.ndarray:
    """Textbook Rodrigues formula, one vector at a time (the slow reference)."""
    out = []
    for v in aa.reshape(-1, 3):
        th = np.linalg.norm(v)
        if th < 1e-12:
            out.append(np.eye(3))
            continue
        k = v / th
        K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
        out.append(np.eye(3) + np.sin(th) * K + (1 - np.cos(th)) * K @ K)
    return np.array(out).reshape(aa.shape[:-1] + (3, 3))


@pytest.fixture
def aa(rng):
    v = rng.normal(size=(7, 5, 3))
    v /= np.linalg.norm(v, axis=-1, keepdims=True)
    return v * rng.uniform(0, np.pi * 0.999, size=(7, 5, 1))


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_axis_angle_matches_naive_and_round_trips(aa, dtype):
    tol = 1e-5 if dtype == np.float32 else 1e-12
    m = R.axis_angle_to_matrix(aa.astype(dtype))
    assert m.shape == (7, 5, 3, 3) and m.dtype == dtype
    np.testing.assert_allclose(m, naive_rodrigues(aa), atol=tol * 10)
    np.testing.assert_allclose(R.matrix_to_axis_angle(m), aa, atol=tol * 100)


def test_quaternion_is_wxyz_and_round_trips(aa):
    q = R.axis_angle_to_quat_wxyz(aa)
    # wxyz: w = cos(theta/2) and is the first component.
    np.testing.assert_allclose(q[..., 0], np.cos(np.linalg.norm(aa, axis=-1) / 2), atol=1e-12)
    m = R.quat_wxyz_to_matrix(q)
    np.testing.assert_allclose(m, naive_rodrigues(aa), atol=1e-12)
    np.testing.assert_allclose(R.matrix_to_quat_wxyz(m), q, atol=1e-12)
    np.testing.assert_allclose(R.quat_wxyz_to_axis_angle(q), aa, atol=1e-10)


def test_quat_90_deg_about_z():
    q = np.array([np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)])
    np.testing.assert_allclose(R.quat_wxyz_to_matrix(q) @ [1, 0, 0], [0, 1, 0], atol=1e-12)


def test_quat_to_matrix_closed_form_matches_scipy_on_unnormalised_batches(rng):
    from scipy.spatial.transform import Rotation

    q = rng.normal(size=(5, 6, 4)) * rng.uniform(0.2, 3.0, size=(5, 6, 1))  # any norm: normalised inside
    want = Rotation.from_quat(q.reshape(-1, 4), scalar_first=True).as_matrix().reshape(5, 6, 3, 3)
    got = R.quat_wxyz_to_matrix(q)
    assert got.shape == (5, 6, 3, 3) and got.dtype == np.float64
    np.testing.assert_allclose(got, want, atol=1e-14)
    got32 = R.quat_wxyz_to_matrix(q.astype(np.float32))
    assert got32.dtype == np.float32
    np.testing.assert_allclose(got32, want, atol=2e-6)
    with pytest.raises(ValueError, match="zero norm"):
        R.quat_wxyz_to_matrix(np.array([[1.0, 0, 0, 0], [0.0, 0, 0, 0]]))
    with pytest.raises(ValueError, match="trailing shape"):
        R.quat_wxyz_to_matrix(np.ones((2, 3)))


def test_rot6d_round_trip_and_gram_schmidt(aa, rng):
    m = R.axis_angle_to_matrix(aa)
    r6 = R.matrix_to_rot6d(m)
    assert r6.shape == (7, 5, 6)
    np.testing.assert_allclose(r6[..., :3], m[..., :, 0])
    np.testing.assert_allclose(R.rot6d_to_matrix(r6), m, atol=1e-12)
    noisy = R.rot6d_to_matrix(r6 + 0.05 * rng.normal(size=r6.shape))
    np.testing.assert_allclose(noisy @ np.swapaxes(noisy, -1, -2), np.broadcast_to(np.eye(3), noisy.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(noisy), 1.0, atol=1e-12)


def test_euler_intrinsic_order():
    # BVH "Zrotation Xrotation Yrotation" = intrinsic ZXY = Rz @ Rx @ Ry.
    a = np.array([0.3, -0.4, 1.1])
    rz, rx, ry = (R.axis_angle_to_matrix(np.array(v) * s) for v, s in (([0, 0, 1], a[0]), ([1, 0, 0], a[1]), ([0, 1, 0], a[2])))
    np.testing.assert_allclose(R.euler_to_matrix(a, "ZXY"), rz @ rx @ ry, atol=1e-12)
    np.testing.assert_allclose(R.matrix_to_euler(rz @ rx @ ry, "ZXY"), a, atol=1e-12)


def test_rotation_angle_and_orthonormalize(aa, rng):
    m = R.axis_angle_to_matrix(aa)
    np.testing.assert_allclose(R.rotation_angle(m), np.linalg.norm(aa, axis=-1), atol=1e-7)
    np.testing.assert_allclose(R.angle_between(m, m), 0.0, atol=1e-7)
    fixed = R.orthonormalize(m + 1e-3 * rng.normal(size=m.shape))
    np.testing.assert_allclose(fixed, m, atol=5e-3)
    np.testing.assert_allclose(np.linalg.det(fixed), 1.0, atol=1e-12)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_torch_matches_numpy(aa, dtype):
    tol = 1e-5 if dtype == torch.float32 else 1e-10
    ta = torch.as_tensor(aa, dtype=dtype)
    m = RT.axis_angle_to_matrix(ta)
    np.testing.assert_allclose(m.numpy(), R.axis_angle_to_matrix(aa), atol=tol)
    np.testing.assert_allclose(RT.matrix_to_axis_angle(m).numpy(), aa, atol=tol * 100)
    np.testing.assert_allclose(RT.matrix_to_quat_wxyz(m).numpy(), R.matrix_to_quat_wxyz(aa_m := R.axis_angle_to_matrix(aa)), atol=tol * 10)
    np.testing.assert_allclose(RT.quat_wxyz_to_matrix(torch.as_tensor(R.matrix_to_quat_wxyz(aa_m), dtype=dtype)).numpy(), aa_m, atol=tol)
    r6 = RT.matrix_to_rot6d(m)
    np.testing.assert_allclose(r6.numpy(), R.matrix_to_rot6d(aa_m), atol=tol)
    np.testing.assert_allclose(RT.rot6d_to_matrix(r6).numpy(), aa_m, atol=tol * 10)
    np.testing.assert_allclose(RT.rotation_angle(m).numpy(), np.linalg.norm(aa, axis=-1), atol=1e-3 if dtype == torch.float32 else 1e-7)


def test_bad_shapes_raise():
    with pytest.raises(ValueError):
        R.axis_angle_to_matrix(np.zeros((4, 2)))
    with pytest.raises(ValueError):
        R.rot6d_to_matrix(np.zeros((4, 5)))


@pytest.mark.parametrize("angle", [1e-7, 3e-9, 0.3, np.pi / 2, np.pi - 1e-7, np.pi - 3e-9, np.pi])
def test_rotation_angle_is_accurate_near_zero_and_pi(angle, rng):
    """Against the angle each rotation was built with (float64 Rodrigues, naive reference) to 1e-9,
    on random axes and as the angle between two random rotations; the arccos of the trace misses
    by ~1e-9 at 1e-7 rad and reads 0 at 3e-9, which is why it is not used."""
    axes = rng.normal(size=(6, 3))
    axes /= np.linalg.norm(axes, axis=-1, keepdims=True)
    m = naive_rodrigues(axes * angle)
    np.testing.assert_allclose(R.rotation_angle(m), angle, rtol=0, atol=1e-9)
    base = R.axis_angle_to_matrix(rng.normal(size=(6, 3)))
    np.testing.assert_allclose(R.angle_between(base, base @ m), angle, rtol=0, atol=1e-9)
    np.testing.assert_allclose(R.angle_between(base @ m, base), angle, rtol=0, atol=1e-9)
    if angle == 3e-9:
        assert np.arccos(np.clip((np.trace(m, axis1=-2, axis2=-1) - 1) / 2, -1, 1)).max() == 0.0


def test_rotation_angle_keeps_float32_and_batch_shape(rng):
    aa = rng.normal(0, 0.5, (4, 5, 3))  # angles below pi, so the angle is the vector's norm
    m = R.axis_angle_to_matrix(aa).astype(np.float32)
    out = R.rotation_angle(m)
    assert out.dtype == np.float32 and out.shape == (4, 5)
    np.testing.assert_allclose(out, np.linalg.norm(aa, axis=-1), atol=1e-5)
    assert R.angle_between(np.eye(3), np.eye(3)).shape == ()
