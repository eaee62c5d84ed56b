"""Shared parts of the commodity-sensor adapters: gravity and the Euler convention."""

from __future__ import annotations

import math

import numpy as np

from poseaug_stream.units import STANDARD_GRAVITY_M_S2


def euler_zyx_deg_to_quat_wxyz(yaw_deg: float, pitch_deg: float, roll_deg: float) -> np.ndarray:
    """Tait-Bryan angles (yaw about z, then pitch about the new y, then roll about the new x,
    degrees) -> (4,) sensor-to-world quaternion wxyz with w >= 0: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    hy, hp, hr = (math.radians(a) * 0.5 for a in (yaw_deg, pitch_deg, roll_deg))
    cy, sy, cp, sp, cr, sr = math.cos(hy), math.sin(hy), math.cos(hp), math.sin(hp), math.cos(hr), math.sin(hr)
    q = np.array([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                  cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy])
    return -q if q[0] < 0 else q


def gravity_in_sensor_m_s2(quat_wxyz: np.ndarray) -> np.ndarray:
    """(3,) specific force of gravity seen by a sensor at rest: R^T (0, 0, +g) with z up in the world."""
    w, x, y, z = quat_wxyz
    # third row of R (sensor-to-world) = R^T e_z
    return STANDARD_GRAVITY_M_S2 * np.array([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)])
