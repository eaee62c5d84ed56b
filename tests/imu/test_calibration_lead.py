"""The calibration lead: stand + T-pose + move into the clip, on the clip's body, marked in the file."""

from __future__ import annotations

import numpy as np
import pytest

from poseaug_stream.body.rotations import angle_between
from poseaug_stream.errors import InputError
from poseaug_stream.imu.calibration_lead import (LeadConfig, lead_motion, random_mounting,
                                                 synthesize_with_calibration_lead)
from poseaug_stream.imu.noise import add_imu_noise
from poseaug_stream.data.imu_sequence import ImuSequence, load_imu, save_imu
from poseaug_stream.imu.synth import synthesize_imu
from poseaug_stream.stream.calibration import CalibrationFlow, angle_deg

from .helpers import waving_motion


def test_lead_motion_segments_and_poses():
    clip = waving_motion(120)
    clip.trans_m += [1.2, 0.0, -0.4]
    full, seg = lead_motion(clip)
    assert [s[0] for s in seg] == ["align", "tpose", "to_motion", "motion"]
    assert [b - a for _, a, b in seg] == [450, 60 + 450, 90, 120]  # 7.5 s, 1 + 7.5 s, 1.5 s at 60 Hz
    assert seg[-1][2] == full.num_frames
    # the clip is untouched after the lead
    np.testing.assert_array_equal(full.rotations[seg[-1][1]:], clip.rotations)
    np.testing.assert_array_equal(full.trans_m[seg[-1][1]:], clip.trans_m)
    # the held T-pose is SMPL's rest pose; standing, the arms hang 75 deg below horizontal
    tpose = full.rotations[seg[1][2] - 300:seg[1][2]]
    np.testing.assert_allclose(tpose, np.broadcast_to(np.eye(3), tpose.shape), atol=1e-12)
    g, _ = full.slice(0, 1).forward_kinematics()
    left_arm_dir = g[0, 18] @ np.array([1.0, 0.0, 0.0])
    assert np.degrees(np.arcsin(-left_arm_dir[1])) == pytest.approx(75.0, abs=1e-6)
    # the body stands still where the clip starts and moves into its first frame smoothly
    stand = full.trans_m[:seg[2][1], [0, 2]]
    np.testing.assert_allclose(stand, np.broadcast_to([1.2, -0.4], stand.shape), atol=1e-12)
    step = np.degrees(angle_between(full.rotations[seg[2][1] - 1:seg[3][1] + 1][1:],
                                    full.rotations[seg[2][1] - 1:seg[3][1] + 1][:-1]))
    assert step.max() < 3.0  # at most 3 deg a frame: no jump into the clip


def test_lead_feet_at_the_clips_floor_height():
    clip = waving_motion(60)
    clip.trans_m[:, 1] += 0.37  # a clip whose floor is not at y = 0
    full, seg = lead_motion(clip)
    _, j = full.forward_kinematics()
    feet = [7, 8, 10, 11]
    assert j[0, feet, 1].min() == pytest.approx(j[seg[-1][1], feet, 1].min(), abs=1e-9)


@pytest.mark.parametrize("noise", ["none", "realistic"])
def test_the_flow_calibrates_on_the_lead_and_recovers_the_mounting(noise):
    mount = random_mounting(40.0, seed=3)
    imu = synthesize_with_calibration_lead(waving_motion(120), mounting=mount, config=LeadConfig(seed=3))
    if noise != "none":
        imu = add_imu_noise(imu, noise, seed=3)
    assert imu.frame == "sensor" and imu.motion_start == 1050
    np.testing.assert_array_equal(imu.mounting, mount)
    flow = CalibrationFlow()
    cal = None
    for i in range(imu.num_frames):
        cal = flow.feed(i / imu.fps, imu.ori[i], imu.acc_m_s2[i])
        if cal is not None:
            break
    assert cal is not None and flow.rejections == [], flow.rejections
    assert i < imu.segments[1][2]  # done within the T-pose segment
    tol = 0.05 if noise == "none" else 1.0
    err = angle_deg(cal.r_sb, np.swapaxes(mount, -1, -2))
    assert err.max() < tol, err
    assert float(angle_deg(cal.r_gi, np.eye(3))) < tol


def test_held_reference_sensor_reads_the_body_axes_and_gravity():
    imu = synthesize_with_calibration_lead(waving_motion(60), mounting=random_mounting(30.0, seed=1))
    a, b = imu.segments[0][1:]
    assert angle_deg(imu.ori[a:b, 0], np.eye(3)).max() < 1.5  # 0.2 deg RMS tremor
    np.testing.assert_allclose(np.linalg.norm(imu.acc_m_s2[a:b, 0], axis=-1), 9.81, atol=1e-9)
    # the other sensors are strapped on with their mounting: the pelvis in the rest pose is mount[5]
    np.testing.assert_allclose(imu.ori[a:b, 5], np.broadcast_to(imu.mounting[5], (b - a, 3, 3)), atol=1e-12)


def test_random_mounting_angles_and_seed():
    m = random_mounting(40.0, seed=7)
    ang = angle_deg(m, np.eye(3))
    assert ang.min() >= 12.0 - 1e-9 and ang.max() <= 40.0 + 1e-9
    np.testing.assert_array_equal(m, random_mounting(40.0, seed=7))
    assert angle_deg(m, random_mounting(40.0, seed=8)).min() > 0.1
    with pytest.raises(InputError, match="mounting_deg"):
        random_mounting(200.0)


def test_lead_config_rejects_nonsense():
    with pytest.raises(InputError, match="align_s"):
        LeadConfig(align_s=0.0)
    with pytest.raises(InputError, match="tremor_deg"):
        LeadConfig(tremor_deg=10.0)


def test_segments_and_mounting_round_trip_and_slice(tmp_path):
    imu = synthesize_with_calibration_lead(waving_motion(60), mounting=random_mounting(20.0))
    save_imu(tmp_path / "imu.npz", imu)
    back = load_imu(tmp_path / "imu.npz")
    assert back.segments == imu.segments
    np.testing.assert_array_equal(back.mounting, imu.mounting)
    clip = back.without_calibration_lead()
    assert clip.num_frames == 60 and clip.segments == (("motion", 0, 60),) and clip.motion_start == 0
    part = back.slice(400, 500)
    assert part.segments == (("align", 0, 50), ("tpose", 50, 100))
    # a plain synthesis has no lead: every frame is motion
    plain = synthesize_imu(waving_motion(30))
    assert plain.motion_start == 0 and plain.segments == () and plain.mounting is None


def test_hostile_segments_are_one_line_errors(tmp_path):
    imu = synthesize_imu(waving_motion(30), frame="sensor")
    with pytest.raises(InputError, match=r"segments: x: frames \[20, 40\) are not within \[0, 30\)"):
        ImuSequence(imu.ori, imu.acc_m_s2, imu.fps, "sensor", imu.sites, segments=(("x", 20, 40),))
    save_imu(tmp_path / "ok.npz", imu)
    arrays = dict(np.load(tmp_path / "ok.npz"))
    for extra, field in (({"segment_names": np.array(["a"])}, "segment_frames"),
                         ({"segment_names": np.array(["a"]), "segment_frames": np.array([[0.5, 3.0]])},
                          "segment_frames"),
                         ({"segment_names": np.array(["a"]), "segment_frames": np.array([[5, 3]])}, "segments"),
                         ({"mounting": np.zeros((2, 3, 3))}, "mounting")):
        np.savez(tmp_path / "bad.npz", **arrays, **extra)
        with pytest.raises(InputError) as info:
            load_imu(tmp_path / "bad.npz")
        assert str(info.value).startswith(f"{tmp_path / 'bad.npz'}: {field}: "), str(info.value)
