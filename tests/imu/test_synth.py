import numpy as np
import pytest

from poseaug_stream.body.rotations import axis_angle_to_matrix
from poseaug_stream.errors import InputError
from poseaug_stream.imu.frames import sensor_specific_force_to_global_free_acc
from poseaug_stream.units import GRAVITY_M_S2
from poseaug_stream.imu.sites import load_sites
from poseaug_stream.imu.synth import finite_difference_acc, smoothing_frames, synthesize_imu

from .helpers import make_motion, static_motion, waving_motion


def _naive_transpose_acc(p: np.ndarray, fps: float, n: int) -> np.ndarray:
    """TransPose's _syn_acc written frame by frame, as the reference."""
    t_len = p.shape[0]
    acc = np.zeros_like(p)
    for t in range(1, t_len - 1):
        acc[t] = (p[t - 1] - 2 * p[t] + p[t + 1]) * fps**2
    for t in range(n, t_len - n):
        acc[t] = (p[t - n] - 2 * p[t] + p[t + n]) * fps**2 / n**2
    return acc


@pytest.mark.parametrize("n", [1, 2, 4, 8])
def test_finite_difference_matches_naive(rng, n):
    p = np.cumsum(rng.normal(size=(40, 6, 3)), axis=0) * 0.01
    np.testing.assert_allclose(finite_difference_acc(p, 60.0, n), _naive_transpose_acc(p, 60.0, n), rtol=1e-12, atol=1e-9)


def test_smoothing_span_scales_with_fps():
    assert [smoothing_frames(f) for f in (60, 120, 30, 100, 25)] == [4, 8, 2, 7, 2]
    assert smoothing_frames(60, smooth_n=1) == 1 and smoothing_frames(10) == 1


def test_constant_velocity_gives_zero_acceleration():
    fps, t_len = 60.0, 90
    t = np.arange(t_len) / fps
    pose = np.zeros((24, 3))
    pose[18] = [0.0, 0.7, 0.2]
    pose[4] = [0.5, 0.0, 0.0]
    pose[0] = [0.1, 1.0, 0.0]
    motion = make_motion(np.broadcast_to(pose, (t_len, 24, 3)), np.stack([1.3 * t, 0.1 * t, -0.7 * t], 1) + [2.0, 0.0, 5.0], fps)
    acc = synthesize_imu(motion).acc_m_s2
    assert np.abs(acc[1:-1]).max() < 1e-9
    assert np.all(acc[[0, -1]] == 0.0)  # TransPose zero padding


def test_translation_on_a_circle_gives_centripetal_acceleration():
    fps, t_len, r, w = 60.0, 240, 1.5, 2 * np.pi * 0.5
    t = np.arange(t_len) / fps
    trans = np.stack([r * np.cos(w * t), np.zeros_like(t), r * np.sin(w * t)], 1)
    imu = synthesize_imu(make_motion(np.zeros((t_len, 24, 3)), trans, fps))
    n = smoothing_frames(fps)
    a = imu.acc_m_s2[n:-n]
    np.testing.assert_allclose(np.linalg.norm(a, axis=-1), w**2 * r, rtol=0.01)
    to_centre = -trans[n:-n, None, :] / r
    cos = np.sum(a * to_centre, -1) / np.linalg.norm(a, axis=-1)
    assert cos.min() > 0.9999


def test_spinning_body_gives_w2r_towards_the_axis():
    """Root yaws at w: every site runs on a horizontal circle around the root's vertical axis."""
    fps, t_len, w = 60.0, 240, 2 * np.pi * 0.5
    t = np.arange(t_len) / fps
    aa = np.zeros((t_len, 24, 3))
    aa[:, 0, 1] = w * t
    motion = make_motion(aa, np.zeros((t_len, 3)), fps)
    imu = synthesize_imu(motion)
    glob, joints = motion.forward_kinematics()
    sites = load_sites()
    skel = motion.skeleton()
    local = np.stack([s.local_offset_m(skel) for s in sites])
    pos = joints[:, [s.joint for s in sites]] + np.einsum("tsij,sj->tsi", glob[:, [s.joint for s in sites]], local)
    centre = pos.copy()
    centre[..., [0, 2]] = joints[:, None, 0][..., [0, 2]]
    radius = np.linalg.norm(pos - centre, axis=-1)  # constant per site
    assert radius.min() > 0.05
    n = smoothing_frames(fps)
    a = imu.acc_m_s2[n:-n]
    np.testing.assert_allclose(np.linalg.norm(a, axis=-1), w**2 * radius[n:-n], rtol=0.01)
    to_centre = (centre - pos)[n:-n] / radius[n:-n, :, None]
    assert (np.sum(a * to_centre, -1) / np.linalg.norm(a, axis=-1)).min() > 0.9999


def test_orientations_are_fk_global_rotations(rng):
    motion = waving_motion()
    glob, _ = motion.forward_kinematics()
    joints = [18, 19, 4, 5, 15, 0]
    imu = synthesize_imu(motion)
    np.testing.assert_allclose(imu.ori, glob[:, joints], atol=1e-12)
    mount = axis_angle_to_matrix(rng.normal(size=(6, 3)))
    mounted = synthesize_imu(motion, mounting=mount)
    np.testing.assert_allclose(mounted.ori, glob[:, joints] @ mount, atol=1e-12)
    assert imu.sites == ("left_forearm", "right_forearm", "left_lower_leg", "right_lower_leg", "head", "pelvis")


def test_sensor_frame_at_rest_reads_plus_g_on_up_axis(rng):
    pose = rng.normal(scale=0.5, size=(24, 3))
    imu = synthesize_imu(static_motion(30, poses_aa=pose), frame="sensor")
    # Each sensor's up axis (global +Y seen from the sensor) carries +9.81 and nothing else.
    up_in_sensor = imu.ori[..., 1, :]
    np.testing.assert_allclose(imu.acc_m_s2, GRAVITY_M_S2 * up_in_sensor, atol=1e-9)
    tpose = synthesize_imu(static_motion(30), frame="sensor")
    np.testing.assert_allclose(tpose.acc_m_s2, np.broadcast_to([0.0, 9.81, 0.0], (30, 6, 3)), atol=1e-9)


def test_sensor_and_global_frames_round_trip():
    motion = waving_motion()
    g = synthesize_imu(motion, frame="global")
    s = synthesize_imu(motion, frame="sensor")
    assert s.frame == "sensor" and g.frame == "global"
    np.testing.assert_allclose(sensor_specific_force_to_global_free_acc(s.acc_m_s2, s.ori), g.acc_m_s2, atol=1e-9)


def test_gyro_of_constant_rate_rotation(rng):
    fps, t_len = 60.0, 120
    t = np.arange(t_len) / fps
    axis = np.array([0.3, 0.9, -0.3]) / np.linalg.norm([0.3, 0.9, -0.3])
    rate = 2.5  # rad/s
    aa = np.zeros((t_len, 24, 3))
    aa[:, 0] = t[:, None] * rate * axis
    motion = make_motion(aa, np.zeros((t_len, 3)), fps)
    imu = synthesize_imu(motion)
    # The T-posed body turns rigidly about a fixed axis: every sensor's rate is axis * rate.
    np.testing.assert_allclose(imu.gyro_rad_s, np.broadcast_to(rate * axis, (t_len, 6, 3)), atol=1e-9)
    mount = axis_angle_to_matrix(rng.normal(size=(6, 3)))
    mounted = synthesize_imu(motion, mounting=mount)
    np.testing.assert_allclose(mounted.gyro_rad_s[5], mount.transpose(0, 2, 1) @ (rate * axis), atol=1e-9)


def test_mesh_mode_uses_the_site_vertices():
    fps, t_len = 60.0, 40
    t = np.arange(t_len) / fps
    motion = static_motion(t_len, fps)
    accel = np.array([[1.0, 2.0, -3.0], [0.0, -9.0, 0.5], [4.0, 0.0, 0.0], [0.0, 0.0, 1.0], [-2.0, 1.0, 0.0], [0.5, 0.5, 0.5]])
    verts = np.zeros((t_len, 6890, 3))
    idx = [s.smpl_vertex for s in load_sites()]
    verts[:, idx] = 0.5 * t[:, None, None] ** 2 * accel + 0.2 * t[:, None, None]  # constant acceleration
    imu = synthesize_imu(motion, vertices=verts)
    np.testing.assert_allclose(imu.acc_m_s2[1:-1], np.broadcast_to(accel, (t_len - 2, 6, 3)), atol=1e-8)
    assert np.all(imu.acc_m_s2[[0, -1]] == 0.0)
    reflect = synthesize_imu(motion, vertices=verts, ends="reflect")
    np.testing.assert_allclose(reflect.acc_m_s2, np.broadcast_to(accel, (t_len, 6, 3)), atol=1e-8)
    assert imu.source.startswith("virtual:mesh")
    with pytest.raises(InputError, match="vertices"):
        synthesize_imu(motion, vertices=verts[:, :3000])


def test_bad_input_is_named():
    with pytest.raises(InputError, match="at least 3 frames"):
        synthesize_imu(static_motion(2))
    with pytest.raises(InputError, match="frame"):
        synthesize_imu(static_motion(5), frame="body")
    with pytest.raises(InputError, match="mounting"):
        synthesize_imu(static_motion(5), mounting=np.ones((6, 3, 3)))
    with pytest.raises(InputError, match="smooth_n"):
        synthesize_imu(static_motion(5), smooth_n=0)
