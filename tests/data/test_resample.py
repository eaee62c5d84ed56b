"""Resampling motions and IMU data: exact at shared samples, geodesic in between."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

from poseaug_stream.body.rotations import axis_angle_to_matrix
from poseaug_stream.data.motion import MotionSequence
from poseaug_stream.data.resample import resample_imu, resample_motion, resample_times, slerp_matrices
from poseaug_stream.errors import InputError
from poseaug_stream.data.imu_sequence import ImuSequence

AXIS_ROOT = np.array([0.0, 1.0, 0.0])
AXIS_KNEE = np.array([1.0, 0.0, 0.0])


def _ramp_motion(num_frames: int, fps: float, rate_rad_s: float = 2.0) -> MotionSequence:
    """Root turning about Y and left knee bending about X at constant angular rates; linear trans."""
    t = np.arange(num_frames) / fps
    aa = np.zeros((num_frames, 24, 3))
    aa[:, 0] = AXIS_ROOT * (rate_rad_s * t)[:, None]
    aa[:, 4] = AXIS_KNEE * (0.5 * rate_rad_s * t)[:, None]
    trans = np.stack([t, 0.9 + 0 * t, -2 * t], -1)
    extras = {"contact": (np.arange(num_frames) % 3 == 0), "force_n": 10.0 * t[:, None] * np.ones((1, 2)),
              "label": np.array([7])}
    return MotionSequence(axis_angle_to_matrix(aa), trans, fps, name="ramp", extras=extras)


def test_120_to_60_copies_shared_samples_exactly():
    m = _ramp_motion(240, 120.0)
    r = resample_motion(m, 60.0)
    assert r.fps == 60.0 and r.num_frames == 120
    assert np.array_equal(r.rotations, m.rotations[::2])
    assert np.array_equal(r.trans_m, m.trans_m[::2])
    assert np.array_equal(r.extras["contact"], m.extras["contact"][::2])
    assert np.array_equal(r.extras["force_n"], m.extras["force_n"][::2])
    assert np.array_equal(r.extras["label"], [7])  # not per-frame: untouched


def test_halfway_slerp_on_a_ramp_is_the_middle_angle():
    m = _ramp_motion(61, 60.0)
    up = resample_motion(m, 120.0)
    assert up.num_frames == 121
    assert np.array_equal(up.rotations[::2], m.rotations)
    t_mid = (np.arange(60) + 0.5) / 60.0
    want_root = axis_angle_to_matrix(AXIS_ROOT * (2.0 * t_mid)[:, None])
    want_knee = axis_angle_to_matrix(AXIS_KNEE * (1.0 * t_mid)[:, None])
    np.testing.assert_allclose(up.rotations[1::2, 0], want_root, atol=1e-12)
    np.testing.assert_allclose(up.rotations[1::2, 4], want_knee, atol=1e-12)
    np.testing.assert_allclose(up.trans_m[1::2], np.stack([t_mid, 0.9 + 0 * t_mid, -2 * t_mid], -1), atol=1e-12)
    np.testing.assert_allclose(up.rotations[:, 1], np.broadcast_to(np.eye(3), (121, 3, 3)), atol=1e-15)
    # float extras linear, bools nearest (ties at .5 go up)
    np.testing.assert_allclose(up.extras["force_n"][1::2], 10.0 * t_mid[:, None] * np.ones((1, 2)), atol=1e-12)
    assert np.array_equal(up.extras["contact"][1::2], m.extras["contact"][1:])


def test_arbitrary_rates_match_scipy_slerp(rng):
    n, fps_src, fps = 50, 50.0, 60.0
    rot = Rotation.random(n * 24, random_state=3).as_matrix().reshape(n, 24, 3, 3)
    m = MotionSequence(rot, rng.normal(size=(n, 3)), fps_src)
    r = resample_motion(m, fps)
    pos = resample_times(n, fps_src, fps)
    assert r.num_frames == len(pos) == int(np.floor(49 * 60 / 50)) + 1
    for j in (0, 7, 23):
        want = Slerp(np.arange(n), Rotation.from_matrix(rot[:, j]))(pos).as_matrix()
        np.testing.assert_allclose(r.rotations[:, j], want, atol=1e-10)
    np.testing.assert_allclose(r.trans_m, np.stack([np.interp(pos, np.arange(n), m.trans_m[:, k]) for k in range(3)], -1),
                               atol=1e-12)


def test_slerp_takes_the_short_way_across_pi():
    r0 = axis_angle_to_matrix(np.array([0, 0, np.deg2rad(170)]))
    r1 = axis_angle_to_matrix(np.array([0, 0, np.deg2rad(-170)]))
    mid = slerp_matrices(r0, r1, np.array(0.5))
    np.testing.assert_allclose(mid, axis_angle_to_matrix(np.array([0, 0, np.pi])), atol=1e-12)


@pytest.mark.parametrize("num_frames,fps_src,fps", [(240, 120, 60), (241, 120, 60), (100, 60, 120), (37, 100, 60),
                                                     (1000, 59.94, 60), (1, 120, 60), (2, 120, 30)])
def test_duration_is_preserved_within_one_frame(num_frames, fps_src, fps):
    pos = resample_times(num_frames, fps_src, fps)
    n = len(pos)
    assert abs(n / fps - num_frames / fps_src) <= 1.0 / fps + 1e-9
    assert (n - 1) / fps <= (num_frames - 1) / fps_src + 1e-9  # never extrapolates
    np.testing.assert_allclose(np.diff(pos), fps_src / fps)


def test_bad_rate():
    with pytest.raises(InputError, match="fps"):
        resample_motion(_ramp_motion(10, 60.0), 0.0)


def _imu(num_frames, fps, timestamps=None):
    t = np.arange(num_frames) / fps if timestamps is None else timestamps
    rv = np.zeros((num_frames, 6, 3))
    rv[..., 2] = (1.5 * t)[:, None] * np.arange(1, 7)
    acc = np.stack([2.0 * t, -t, 0 * t + 9.81], -1)[:, None].repeat(6, 1)
    return ImuSequence(axis_angle_to_matrix(rv), acc, fps, frame="sensor", sites=tuple("abcdef"),
                       gyro_rad_s=np.ones((num_frames, 6, 3)) * t[:, None, None], timestamps_s=timestamps)


def test_imu_120_to_60():
    imu = _imu(240, 120.0)
    r = resample_imu(imu, 60.0)
    assert r.num_frames == 120 and r.fps == 60.0 and r.frame == "sensor" and r.sites == imu.sites
    assert np.array_equal(r.ori, imu.ori[::2])
    assert np.array_equal(r.acc_m_s2, imu.acc_m_s2[::2])
    assert np.array_equal(r.gyro_rad_s, imu.gyro_rad_s[::2])
    assert r.timestamps_s is None


def test_imu_with_jittered_timestamps_is_regridded(rng):
    t = np.cumsum(rng.uniform(0.006, 0.011, 300))
    imu = _imu(300, 120.0, timestamps=t)
    r = resample_imu(imu, 60.0)
    grid = t[0] + np.arange(len(r.timestamps_s)) / 60.0
    np.testing.assert_allclose(r.timestamps_s, grid)
    assert grid[-1] <= t[-1]
    # acceleration is linear in time, so linear interpolation recovers it at the grid times
    np.testing.assert_allclose(r.acc_m_s2[:, 0], np.stack([2 * grid, -grid, 0 * grid + 9.81], -1), atol=1e-12)
    # orientation angle is linear in time and changes < pi between samples: slerp is exact
    want = axis_angle_to_matrix(np.stack([0 * grid, 0 * grid, 1.5 * 3 * grid], -1))
    np.testing.assert_allclose(r.ori[:, 2], want, atol=1e-10)


def test_imu_non_increasing_timestamps():
    with pytest.raises(InputError, match="timestamps_s"):
        resample_imu(_imu(3, 60.0, timestamps=np.array([0.0, 0.02, 0.01])), 30.0)
