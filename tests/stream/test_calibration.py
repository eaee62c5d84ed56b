"""Calibration maths on synthetic data with known mounting rotations and inertial frames."""

from __future__ import annotations

import re

import numpy as np
import pytest

from poseaug_stream.body.rotations import axis_angle_to_matrix, quat_wxyz_to_matrix
from poseaug_stream.errors import InputError
from poseaug_stream.imu.frames import GRAVITY_VECTOR_M_S2
from poseaug_stream.stream.calibration import (Calibration, CalibrationError, CalibrationFlow, CalibrationFlowConfig,
                                               angle_deg, calibrate, global_from_inertial, gravity_specific_force,
                                               heading_of, identity_calibration, load_calibration, mean_rotation,
                                               rotation_between_vectors, save_calibration, stillness, yaw_matrix)
from poseaug_stream.stream.mock.scenario import capture_session, inertial_frame, random_mounting
from tests.stream.live_helpers import feed_flow, tpose_motion, walk_imu


def _random_rotations(rng, n, max_deg=180.0):
    axes = rng.normal(size=(n, 3))
    axes /= np.linalg.norm(axes, axis=-1, keepdims=True)
    return axis_angle_to_matrix(axes * np.radians(rng.uniform(0, max_deg, (n, 1))))


@pytest.mark.parametrize("up", ["y", "z"])
@pytest.mark.parametrize("noise", ["none", "realistic"])
def test_flow_recovers_known_mountings_within_one_degree(up, noise):
    from poseaug_stream.data.procedural import generate_motion

    mount = random_mounting(seed=4, max_deg=45.0)
    r_ig = inertial_frame(211.0, up)
    session = capture_session([generate_motion("walk", seconds=2, seed=1)], mount, r_ig, noise=noise, seed=5)
    flow = CalibrationFlow()
    cal, used = feed_flow(flow, session.imu)
    assert cal is not None and flow.rejections == []
    assert used <= session.segment("tpose")[1]  # done within the preamble
    err = angle_deg(cal.r_sb, session.true_r_sb)
    assert err.max() < (0.05 if noise == "none" else 1.0), err
    assert angle_deg(cal.r_gi, r_ig.T) < (0.05 if noise == "none" else 1.0)
    # applied to the motion, the calibrated bones match the true joint orientations
    a, b = session.segment(session.segments[-1][0])
    bone, _ = cal.apply(session.imu.ori[a:b], session.imu.acc_m_s2[a:b])
    assert np.median(angle_deg(bone, session.ideal_bone_ori[a:b])) < (0.05 if noise == "none" else 1.0)


def test_exact_tpose_and_mounting_in_pure_maths(rng):
    mount = _random_rotations(rng, 6, 60.0)
    r_ig = inertial_frame(-75.0, "z")
    t = tpose_motion(3.0)
    from poseaug_stream.imu.synth import synthesize_imu

    imu = synthesize_imu(t, frame="sensor", mounting=mount)
    ori_i = r_ig @ imu.ori
    align_ori = ori_i.copy()
    align_ori[:, 0] = r_ig  # sensor 1 on the body axes: R_IS = R_IG
    align_f = imu.acc_m_s2.copy()
    align_f[:, 0] = gravity_specific_force(np.eye(3))
    cal = calibrate(align_ori, align_f, ori_i, imu.acc_m_s2)
    np.testing.assert_allclose(cal.r_sb, np.swapaxes(mount, -1, -2), atol=1e-9)
    np.testing.assert_allclose(cal.r_gi, r_ig.T, atol=1e-9)
    np.testing.assert_allclose(cal.acc_offset_m_s2, 0.0, atol=1e-9)


def test_levelling_removes_the_tilt_of_a_hand_held_sensor():
    r_ig = inertial_frame(30.0, "z")
    tilt = axis_angle_to_matrix(np.radians([6.0, 0.0, -4.0]))  # held 7 deg off level, no yaw error
    held = r_ig @ tilt  # R_IS = R_IG R_GS with R_GS = tilt
    ori = np.repeat(held[None], 50, axis=0)
    f = gravity_specific_force(ori, up_i=np.array([0.0, 0.0, 1.0]))  # I is z-up
    assert angle_deg(global_from_inertial(ori, f, level="none"), r_ig.T) > 6.5
    leveled = global_from_inertial(ori, f, level="axis")
    # up is exact; the heading keeps the small yaw the tilt's axis implies
    np.testing.assert_allclose(leveled @ np.array([0.0, 0.0, 1.0]), [0.0, 1.0, 0.0], atol=1e-9)
    assert angle_deg(leveled, r_ig.T) < 1.0
    # a biased accelerometer does not move the snapped up axis
    biased = f + np.array([0.4, -0.3, 0.2])
    np.testing.assert_allclose(global_from_inertial(ori, biased, "axis"), leveled, atol=1e-12)
    assert angle_deg(global_from_inertial(ori, biased, "gravity"), leveled) > 1.0


def test_apply_converts_specific_force_to_global_free_acceleration(rng):
    """a_G = R_GI R_IS f + g: a sensor at rest reads +9.81 up and gives 0; a known free
    acceleration comes back in G whatever the sensor and inertial orientations."""
    r_gi = _random_rotations(rng, 1)[0]
    r_is = _random_rotations(rng, 6)
    cal = Calibration(r_gi, _random_rotations(rng, 6), np.zeros((6, 3)))
    r_gs = r_gi @ r_is
    a_true = rng.normal(0, 3.0, (6, 3))
    f = np.einsum("sji,sj->si", r_gs, a_true - GRAVITY_VECTOR_M_S2)  # what the sensor measures
    bone, acc = cal.apply(r_is, f)
    np.testing.assert_allclose(acc, a_true, atol=1e-12)
    np.testing.assert_allclose(bone, r_gs @ cal.r_sb, atol=1e-12)
    at_rest = np.einsum("sji,j->si", r_gs, -GRAVITY_VECTOR_M_S2)
    np.testing.assert_allclose(np.linalg.norm(at_rest, axis=-1), 9.81)
    np.testing.assert_allclose(cal.apply(r_is, at_rest)[1], 0.0, atol=1e-12)
    offset = Calibration(r_gi, cal.r_sb, np.full((6, 3), 0.25))
    np.testing.assert_allclose(offset.apply(r_is, at_rest)[1], -0.25, atol=1e-12)
    # the quaternion form agrees with the matrix form
    from poseaug_stream.body.rotations import matrix_to_quat_wxyz

    q = matrix_to_quat_wxyz(r_is)
    np.testing.assert_allclose(cal.apply_quat(q, f)[0], bone, atol=1e-12)


def test_flow_rejects_a_moving_user_then_accepts():
    session_still = capture_session([], random_mounting(1), inertial_frame(0.0), noise="realistic", seed=3)
    walking = walk_imu(8.0)
    prompts = []
    flow = CalibrationFlow(CalibrationFlowConfig(countdown_s=1.0, capture_s=2.0), on_prompt=prompts.append)
    # step 1 while walking: rejected, and told what moved
    cal, _ = feed_flow(flow, walking)
    assert cal is None and flow.step == 0 and flow.attempt > 1
    assert any("moved too much" in p and "left_forearm" in p for p in prompts)
    # then the real preamble (on the same clock): accepted once a whole window is still
    rejected = len(flow.rejections)
    cal, _ = feed_flow(flow, session_still.imu, t0=walking.num_frames / walking.fps)
    assert cal is not None and flow.phase == "done"
    assert angle_deg(cal.r_sb, session_still.true_r_sb).max() < 1.0
    assert rejected >= 2 and cal.info["rejections"] == flow.rejections
    assert "  1..." in prompts and any("hold still" in p for p in prompts)  # countdown, capture


def test_flow_gives_up_after_max_attempts():
    flow = CalibrationFlow(CalibrationFlowConfig(countdown_s=0.0, capture_s=0.5, max_attempts=2))
    with pytest.raises(CalibrationError) as info:
        feed_flow(flow, walk_imu(6.0))
    msg = str(info.value)
    assert "\n" not in msg
    assert re.match(r"calibration did not finish: step [12]/2 was rejected 2 times, last: \w+ turned [0-9.]+ deg RMS "
                    r"\(max 3\)", msg), msg
    assert "holding sensor 1 (left_forearm) with its axes on your body's" in msg and "for 0.5 s, then stand still in a T-pose for 0.5 s" in msg


def test_stillness_numbers(rng):
    base = _random_rotations(rng, 6)
    still = np.repeat(base[None], 100, axis=0) @ axis_angle_to_matrix(rng.normal(0, np.radians(0.3), (100, 6, 3)))
    f = rng.normal(0, 0.01, (100, 6, 3)) + 9.81
    rep = stillness(still, f, 3.0, 0.5)
    assert rep.still and rep.rotation_rms_deg.max() < 1.0
    moving = still @ axis_angle_to_matrix(np.linspace(0, 1, 100)[:, None, None] * np.array([0, 0.6, 0]))
    assert not stillness(moving, f, 3.0, 0.5).still
    assert not stillness(still, f + rng.normal(0, 1.0, f.shape), 3.0, 0.5).still


def test_heading_reset_turns_the_pelvis_forward(rng):
    cal = identity_calibration()
    pelvis = yaw_matrix(np.radians(70.0)) @ axis_angle_to_matrix(np.radians([5.0, 0.0, 3.0]))
    assert abs(np.degrees(heading_of(pelvis)) - 70.0) < 1.0
    new = cal.heading_reset(pelvis)
    ori = np.tile(np.eye(3), (6, 1, 1))
    ori[5] = pelvis
    bone, _ = new.apply(ori, np.zeros((6, 3)))
    assert abs(heading_of(bone[5])) < 1e-9
    assert "heading_reset" in new.method


def test_rotation_helpers(rng):
    a, b = rng.normal(size=3), rng.normal(size=3)
    r = rotation_between_vectors(a, b)
    np.testing.assert_allclose(r @ (a / np.linalg.norm(a)), b / np.linalg.norm(b), atol=1e-12)
    np.testing.assert_allclose(rotation_between_vectors(a, -a) @ a, -a, atol=1e-12)
    rots = _random_rotations(rng, 1)[0] @ axis_angle_to_matrix(rng.normal(0, 0.01, (200, 3)))
    m = mean_rotation(rots)
    np.testing.assert_allclose(m @ m.T, np.eye(3), atol=1e-12)
    assert angle_deg(m, rots).mean() < 1.0
    for dtype in (np.float32, np.float64):  # fast path against a naive one, both precisions
        q = rng.normal(size=(6, 4)).astype(dtype)
        q /= np.linalg.norm(q, axis=-1, keepdims=True)
        cal = identity_calibration()
        bone, _ = cal.apply_quat(q, np.zeros((6, 3), dtype))
        naive = np.stack([quat_wxyz_to_matrix(qi.astype(np.float64)) for qi in q])
        np.testing.assert_allclose(bone, naive, atol=1e-6 if dtype == np.float32 else 1e-12)


def test_save_load_round_trip_and_bad_files(tmp_path, rng):
    cal = Calibration(_random_rotations(rng, 1)[0], _random_rotations(rng, 6), rng.normal(size=(6, 3)),
                      method="align+tpose", info={"x": 1})
    save_calibration(tmp_path / "cal.json", cal)
    back = load_calibration(tmp_path / "cal.json")
    np.testing.assert_array_equal(back.r_sb, cal.r_sb)
    np.testing.assert_array_equal(back.r_gi, cal.r_gi)
    assert back.sites == cal.sites and back.info == {"x": 1}
    (tmp_path / "bad.json").write_text('{"format": "something else"}')
    with pytest.raises(InputError, match="format"):
        load_calibration(tmp_path / "bad.json")
    (tmp_path / "short.json").write_text('{"format": "poseaug_stream.calibration", "r_gi": [[1]]}')
    with pytest.raises(InputError):
        load_calibration(tmp_path / "short.json")
    with pytest.raises(InputError, match="no such file"):
        load_calibration(tmp_path / "missing.json")
    with pytest.raises(InputError, match="r_sb"):
        Calibration(np.eye(3), np.zeros((5, 3, 3)), np.zeros((6, 3)))


def test_a_calibration_file_must_hold_rotations_and_plausible_offsets(tmp_path, rng):
    import json

    good = Calibration(_random_rotations(rng, 1)[0], _random_rotations(rng, 6), rng.normal(0, 0.2, (6, 3)))
    save_calibration(tmp_path / "cal.json", good)
    doc = json.loads((tmp_path / "cal.json").read_text())
    cases = {
        "r_gi": [[1e308, 0, 0], [0, 1, 0], [0, 0, 1]],            # finite, not a rotation
        "r_sb": (np.asarray(doc["r_sb"]) * 1.01).tolist(),         # scaled by 1 %
        "acc_offset_m_s2": (np.asarray(doc["acc_offset_m_s2"]) + 500.0).tolist(),
    }
    for field, value in cases.items():
        path = tmp_path / f"bad_{field}.json"
        path.write_text(json.dumps({**doc, field: value}))
        with pytest.raises(InputError) as err:
            load_calibration(path)
        assert str(path) in str(err.value) and field in str(err.value)
    mirrored = np.diag([1.0, 1.0, -1.0])  # orthonormal but a reflection
    with pytest.raises(InputError, match="not a rotation"):
        Calibration(mirrored, _random_rotations(rng, 6), np.zeros((6, 3)))


def test_incomplete_flow_says_how_far_it_got_and_what_to_do():
    flow = CalibrationFlow()
    assert str(flow.incomplete_error()).startswith("calibration did not finish: no IMU sample arrived; stand still ")
    session = capture_session([], random_mounting(2), inertial_frame(0.0), noise="realistic", seed=1)
    cal, _ = feed_flow(flow, session.imu.slice(0, 8 * 60))  # step 1 (6 s) done, 2 s into step 2's countdown
    assert cal is None and flow.step == 1
    msg = str(flow.incomplete_error())
    assert msg == ("calibration did not finish: the samples ended after 8.0 s in step 2/2 (T-pose), attempt 1; "
                   "stand still holding sensor 1 (left_forearm) with its axes on your body's (x left, y up, "
                   "z forward) for 6 s, then stand still in a T-pose for 6 s (a replayed file needs that lead first: "
                   "'poseaug imu synth --calibration-lead')")


def test_a_sensor_sending_zeros_fails_the_calibration_at_once():
    session = capture_session([], random_mounting(2), inertial_frame(0.0), noise="realistic", seed=1)
    imu = session.imu
    imu.acc_m_s2[:, 4] = 0.0  # what the reference firmware sends for a sensor that did not answer
    imu.ori[:, 4] = np.eye(3)
    flow = CalibrationFlow()
    with pytest.raises(CalibrationError, match=r"^calibration failed in step 2/2: head reads 0\.00 m/s\^2 standing "
                                               r"still where a still accelerometer reads 9\.81 \(missing"):
        feed_flow(flow, imu)
    assert flow.rejections == []  # not retried: standing stiller cannot help


def test_gravity_problem_limits():
    from poseaug_stream.stream.calibration import gravity_problem

    f = np.tile([0.0, 9.81, 0.0], (10, 2, 1))
    assert gravity_problem(f, ("a", "b")) is None
    assert gravity_problem(f * 1.4, ("a", "b")) is None  # a badly scaled part still passes
    f[:, 1] *= 1e3 / 9.81  # mg, not m/s^2
    assert gravity_problem(f, ("a", "b")).startswith("b reads 1000.00 m/s^2")
