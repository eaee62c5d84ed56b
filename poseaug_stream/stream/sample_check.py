"""Is a device sample usable? Pure checks on IMU values before they reach calibration and the model.

A sensor reports an all-zero quaternion until its fusion has started, and a hostile or broken
device can send any int16 on the wire (Q14: components in [-2, 2), norms up to 4). Such a
sample is not an orientation: the pipeline counts it (per sensor) and treats the whole sample as
missing, so the gap policy fills its time slot. A quaternion within :data:`QUAT_NORM_TOLERANCE`
of unit norm is used as sent (recordings keep the received values; rotation matrices normalise).
Accelerations and angular rates are int16 on the wire, hence always finite and within
+-163.8 m/s^2 and +-64 rad/s: garbage there is indistinguishable from hard motion and is used as
sent (the device's ``*_clipped`` status bits say when it saturated). Quaternions are wxyz.
"""

from __future__ import annotations

import numpy as np

#: How far a quaternion's norm may be from 1 and still be taken as an orientation (then used
#: normalised). Q14 rounding moves it by at most 6.1e-5; 5 % also admits fixed-point fusion code
#: that renormalises now and then. Anything further is garbage or an unconverged filter.
QUAT_NORM_TOLERANCE = 0.05


def unusable_quaternions(quat_wxyz: np.ndarray, tolerance: float = QUAT_NORM_TOLERANCE) -> np.ndarray:
    """(..., 4) quaternions wxyz -> (...) bool, True where the norm is not within ``tolerance`` of 1
    (zero, far from unit, or not finite)."""
    norm = np.linalg.norm(np.asarray(quat_wxyz, dtype=np.float64), axis=-1)
    return ~(np.abs(norm - 1.0) <= tolerance)
