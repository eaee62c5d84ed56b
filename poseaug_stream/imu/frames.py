"""Pure conversions between the two acceleration conventions, and gyroscope synthesis.

Global free acceleration ``a`` (global frame, m/s^2, gravity excluded, what TransPose uses) and
sensor-frame specific force ``f`` (m/s^2, gravity included, what an accelerometer measures) are
related by ``f = R^T (a - g)`` with ``R`` the sensor-to-global rotation and
``g = (0, -9.81, 0)`` (Y up), so a sensor at rest reads +9.81 along global up. Matrices act on
column vectors; every function takes any batch shape.
"""

from __future__ import annotations

import numpy as np

from poseaug_stream.body.rotations import matrix_to_axis_angle
from poseaug_stream.units import GRAVITY_M_S2

GRAVITY_VECTOR_M_S2 = np.array([0.0, -GRAVITY_M_S2, 0.0])


def _check(vec: np.ndarray, ori: np.ndarray, vec_name: str) -> tuple[np.ndarray, np.ndarray]:
    vec, ori = np.asarray(vec), np.asarray(ori)
    if vec.shape[-1:] != (3,) or ori.shape[-2:] != (3, 3):
        raise ValueError(f"expected {vec_name} (..., 3) and ori (..., 3, 3), got {vec.shape} and {ori.shape}")
    return vec, ori


def global_free_acc_to_sensor_specific_force(acc: np.ndarray, ori: np.ndarray) -> np.ndarray:
    """(..., 3) global free acceleration and (..., 3, 3) sensor-to-global rotations ->
    (..., 3) specific force in the sensor frame, ``R^T (a - g)``, m/s^2."""
    acc, ori = _check(acc, ori, "acc")
    return np.einsum("...ji,...j->...i", ori, acc - GRAVITY_VECTOR_M_S2)


def sensor_specific_force_to_global_free_acc(f: np.ndarray, ori: np.ndarray) -> np.ndarray:
    """(..., 3) sensor-frame specific force and (..., 3, 3) sensor-to-global rotations ->
    (..., 3) global free acceleration, ``R f + g``, m/s^2 (the inverse of the function above)."""
    f, ori = _check(f, ori, "f")
    acc = (ori @ f[..., None])[..., 0]  # a matmul, not einsum: cheaper on the live loop's (6, 3)
    acc += GRAVITY_VECTOR_M_S2
    return acc


def orientation_to_gyro(ori: np.ndarray, fps: float) -> np.ndarray:
    """(T, ..., 3, 3) sensor-to-global rotations sampled at ``fps`` Hz -> (T, ..., 3) angular
    velocity in the sensor frame, rad/s, what a gyroscope measures.

    The one-step increment ``log(R_t^T R_{t+1}) * fps`` is the sensor-frame rate over
    ``[t, t+1]``; its axis is fixed by the increment, so it is the same vector in frame t and
    frame t+1. Frame t takes the mean of the increments before and after it (central), the
    end frames the one increment they have. Exact for a constant rate below ``pi * fps``.
    """
    ori = np.asarray(ori, dtype=np.float64)
    if ori.ndim < 3 or ori.shape[-2:] != (3, 3):
        raise ValueError(f"expected ori (T, ..., 3, 3), got {ori.shape}")
    if not (np.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be positive, got {fps}")
    out = np.zeros(ori.shape[:-1])
    if ori.shape[0] < 2:
        return out
    step = matrix_to_axis_angle(np.swapaxes(ori[:-1], -1, -2) @ ori[1:]) * fps  # (T-1, ..., 3)
    out[0] = step[0]
    out[-1] = step[-1]
    out[1:-1] = 0.5 * (step[:-1] + step[1:])
    return out
