"""Rotation conversions in numpy, over any batch shape.

Backed by ``scipy.spatial.transform.Rotation`` (quaternion to matrix in closed form); this module only handles batch shapes and the
conventions of this package. Quaternions are **wxyz** (scalar first) everywhere here. 6D is the
first two columns of the matrix concatenated, ``[R[:,0], R[:,1]]`` (Zhou et al. 2019), turned
back into a rotation by Gram-Schmidt. Matrices act on column vectors: ``v_parent = R @ v_child``.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


def _flat(x: np.ndarray, tail: tuple[int, ...]) -> tuple[np.ndarray, tuple[int, ...]]:
    x = np.asarray(x)
    if x.shape[x.ndim - len(tail):] != tail:
        raise ValueError(f"expected trailing shape {tail}, got {x.shape}")
    batch = x.shape[: x.ndim - len(tail)]
    return x.reshape((-1,) + tail), batch


def _out_dtype(x: np.ndarray) -> np.dtype:
    return x.dtype if np.issubdtype(x.dtype, np.floating) else np.dtype(np.float64)


def axis_angle_to_matrix(aa: np.ndarray) -> np.ndarray:
    """(..., 3) axis-angle (rotation vector, radians) -> (..., 3, 3) rotation matrices."""
    flat, batch = _flat(aa, (3,))
    m = Rotation.from_rotvec(flat.astype(np.float64)).as_matrix()
    return m.reshape(batch + (3, 3)).astype(_out_dtype(np.asarray(aa)))


def matrix_to_axis_angle(m: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices -> (..., 3) axis-angle with angle in [0, pi]."""
    flat, batch = _flat(m, (3, 3))
    aa = Rotation.from_matrix(flat.astype(np.float64)).as_rotvec()
    return aa.reshape(batch + (3,)).astype(_out_dtype(np.asarray(m)))


def _quat_outer_to_matrix_coefficients() -> tuple[np.ndarray, np.ndarray]:
    """(16, 9) C and (9,) e such that ``R.ravel() = (2 q q^T / |q|^2).ravel() @ C + e`` for wxyz q."""
    w, x, y, z = range(4)
    terms = {(0, 0): [(+1, y, y), (+1, z, z)], (0, 1): [(1, x, y), (-1, w, z)], (0, 2): [(1, x, z), (1, w, y)],
             (1, 0): [(1, x, y), (1, w, z)], (1, 1): [(+1, x, x), (+1, z, z)], (1, 2): [(1, y, z), (-1, w, x)],
             (2, 0): [(1, x, z), (-1, w, y)], (2, 1): [(1, y, z), (1, w, x)], (2, 2): [(+1, x, x), (+1, y, y)]}
    c, e = np.zeros((16, 9)), np.zeros(9)
    for (i, j), parts in terms.items():
        diagonal = i == j
        e[i * 3 + j] = 1.0 if diagonal else 0.0
        for sign, a, b in parts:
            c[a * 4 + b, i * 3 + j] = -1.0 if diagonal else float(sign)
    return c, e


_QUAT_C, _QUAT_E = _quat_outer_to_matrix_coefficients()


def quat_wxyz_to_matrix(q: np.ndarray) -> np.ndarray:
    """(..., 4) quaternions wxyz (normalised here) -> (..., 3, 3) rotation matrices.

    The closed form in float64 (one outer product and one constant matmul), not
    ``Rotation.from_quat``: the live loop converts one (6, 4) sample per frame, where scipy's
    argument handling cost ~0.1 ms of a 0.25 ms frame. The numbers are scipy's to rounding
    (tests/body/test_rotations.py). A zero quaternion is a ValueError, as in scipy."""
    flat, batch = _flat(q, (4,))
    flat = flat.astype(np.float64)
    norm2 = np.einsum("ni,ni->n", flat, flat)
    if (norm2 == 0.0).any():
        raise ValueError("Found zero norm quaternions in `quat`.")
    outer = flat[:, :, None] * (flat * (2.0 / norm2)[:, None])[:, None, :]
    m = outer.reshape(-1, 16) @ _QUAT_C
    m += _QUAT_E
    return m.reshape(batch + (3, 3)).astype(_out_dtype(np.asarray(q)), copy=False)


def matrix_to_quat_wxyz(m: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices -> (..., 4) unit quaternions wxyz with w >= 0."""
    flat, batch = _flat(m, (3, 3))
    q = Rotation.from_matrix(flat.astype(np.float64)).as_quat(canonical=True, scalar_first=True)
    return q.reshape(batch + (4,)).astype(_out_dtype(np.asarray(m)))


def axis_angle_to_quat_wxyz(aa: np.ndarray) -> np.ndarray:
    """(..., 3) axis-angle -> (..., 4) quaternions wxyz with w >= 0."""
    flat, batch = _flat(aa, (3,))
    q = Rotation.from_rotvec(flat.astype(np.float64)).as_quat(canonical=True, scalar_first=True)
    return q.reshape(batch + (4,)).astype(_out_dtype(np.asarray(aa)))


def quat_wxyz_to_axis_angle(q: np.ndarray) -> np.ndarray:
    """(..., 4) quaternions wxyz -> (..., 3) axis-angle."""
    flat, batch = _flat(q, (4,))
    aa = Rotation.from_quat(flat.astype(np.float64), scalar_first=True).as_rotvec()
    return aa.reshape(batch + (3,)).astype(_out_dtype(np.asarray(q)))


def euler_to_matrix(angles_rad: np.ndarray, order: str) -> np.ndarray:
    """(..., 3) Euler angles -> (..., 3, 3). ``order`` as scipy: 'ZXY' intrinsic, 'zxy' extrinsic.

    BVH channel order ``Zrotation Xrotation Yrotation`` is intrinsic 'ZXY'
    (R = Rz @ Rx @ Ry), with angles given in that order.
    """
    flat, batch = _flat(angles_rad, (3,))
    m = Rotation.from_euler(order, flat.astype(np.float64)).as_matrix()
    return m.reshape(batch + (3, 3)).astype(_out_dtype(np.asarray(angles_rad)))


def matrix_to_euler(m: np.ndarray, order: str) -> np.ndarray:
    """(..., 3, 3) -> (..., 3) Euler angles in radians, ``order`` as in :func:`euler_to_matrix`."""
    flat, batch = _flat(m, (3, 3))
    with np.errstate(all="ignore"):
        import warnings

        with warnings.catch_warnings():
            # Gimbal lock is a legitimate outcome for exported angles; scipy warns and still
            # returns a valid decomposition.
            warnings.simplefilter("ignore", UserWarning)
            e = Rotation.from_matrix(flat.astype(np.float64)).as_euler(order)
    return e.reshape(batch + (3,)).astype(_out_dtype(np.asarray(m)))


def matrix_to_rot6d(m: np.ndarray) -> np.ndarray:
    """(..., 3, 3) -> (..., 6): first column then second column."""
    m = np.asarray(m)
    if m.shape[-2:] != (3, 3):
        raise ValueError(f"expected (..., 3, 3), got {m.shape}")
    return np.concatenate([m[..., :, 0], m[..., :, 1]], axis=-1)


def rot6d_to_matrix(r6: np.ndarray) -> np.ndarray:
    """(..., 6) -> (..., 3, 3) by Gram-Schmidt; the inverse of :func:`matrix_to_rot6d`."""
    r6 = np.asarray(r6)
    if r6.shape[-1] != 6:
        raise ValueError(f"expected (..., 6), got {r6.shape}")
    a, b = r6[..., :3], r6[..., 3:]
    eps = np.finfo(_out_dtype(r6)).tiny
    x = a / np.maximum(np.linalg.norm(a, axis=-1, keepdims=True), eps)
    b = b - np.sum(x * b, axis=-1, keepdims=True) * x
    y = b / np.maximum(np.linalg.norm(b, axis=-1, keepdims=True), eps)
    z = np.cross(x, y)
    return np.stack([x, y, z], axis=-1)


def orthonormalize(m: np.ndarray) -> np.ndarray:
    """(..., 3, 3) nearly-rotation -> nearest rotation by SVD (det +1)."""
    u, _, vt = np.linalg.svd(np.asarray(m))
    d = np.sign(np.linalg.det(u @ vt))
    u = u.copy()
    u[..., :, -1] *= d[..., None]
    return u @ vt


def rotation_angle(m: np.ndarray) -> np.ndarray:
    """(..., 3, 3) -> (...) rotation angle in radians, in [0, pi], in the input's float dtype.

    The one rotation-angle helper of the package. ``atan2(sin, cos)`` with ``sin`` from the
    skew-symmetric part and ``cos`` from the trace: accurate to rounding at every angle, where
    ``arccos((trace - 1) / 2)`` loses half the digits near 0 and pi (at 1e-7 rad it is off by
    ~1e-9, and it reads 0 below ~1e-8).
    """
    m = np.asarray(m)
    cos = (np.trace(m, axis1=-2, axis2=-1) - 1.0) / 2.0
    skew = np.stack([m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]], -1)
    sin = np.linalg.norm(skew, axis=-1) / 2.0
    return np.arctan2(sin, cos)


def angle_between(m1: np.ndarray, m2: np.ndarray) -> np.ndarray:
    """(..., 3, 3) x2 -> (...) angle in radians of ``m1^T m2``, the rotation taking ``m1`` to
    ``m2`` (:func:`rotation_angle`: pass float64 for float64 accuracy)."""
    return rotation_angle(np.swapaxes(m1, -1, -2) @ m2)
