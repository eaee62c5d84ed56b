"""The orientation column of the IMU plot: Euler angles that stay one curve through a turn."""

from __future__ import annotations

import numpy as np

from poseaug_stream.body.rotations import axis_angle_to_matrix
from poseaug_stream.imu.plot import orientation_euler_deg


def test_a_turn_past_180_degrees_is_one_curve():
    yaw = np.linspace(-150.0, -250.0, 101)  # turning right through -180
    rot = axis_angle_to_matrix(np.radians(yaw)[:, None, None] * np.array([0.0, 1.0, 0.0]))  # (T, 1, 3, 3)
    e = orientation_euler_deg(rot)
    np.testing.assert_allclose(e[:, 0, 0], yaw, atol=1e-9)
    assert np.abs(np.diff(e[:, 0, 0])).max() < 1.01
    np.testing.assert_allclose(e[:, 0, 1:], 0.0, atol=1e-9)


def test_pitch_and_roll_read_as_before_without_wraps():
    rng = np.random.default_rng(0)
    small = axis_angle_to_matrix(0.3 * rng.normal(size=(50, 2, 3)))
    e = orientation_euler_deg(small)
    assert np.abs(e).max() < 180.0
    back = (axis_angle_to_matrix(np.radians(e[..., 0:1]) * np.array([0.0, 1.0, 0.0]))
            @ axis_angle_to_matrix(np.radians(e[..., 1:2]) * np.array([1.0, 0.0, 0.0]))
            @ axis_angle_to_matrix(np.radians(e[..., 2:3]) * np.array([0.0, 0.0, 1.0])))
    np.testing.assert_allclose(back, small, atol=1e-9)  # intrinsic Y, then X, then Z
