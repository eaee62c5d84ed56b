"""``generate_motion``: the kinds, input checks, output format, determinism by seed."""

from __future__ import annotations

import math

import numpy as np
import pytest

from poseaug_stream.body.skeleton import load_skeleton
from poseaug_stream.data.procedural import GENERATED_KINDS, generate_motion, normalise_kind
from poseaug_stream.data.motion import MotionSequence, load_motion, save_motion
from poseaug_stream.errors import InputError

EXPECTED_KINDS = {"walk", "run", "turn", "side_step", "squat", "jumping_jacks", "arm_raise", "wave", "stairs_up",
                  "stairs_down", "sit_stand", "stand", "tpose", "mixed"}


def test_kind_names():
    assert isinstance(GENERATED_KINDS, tuple)
    assert set(GENERATED_KINDS) == EXPECTED_KINDS
    assert len(GENERATED_KINDS) == len(EXPECTED_KINDS)


@pytest.mark.parametrize("spelling, kind", [("side-step", "side_step"), ("Jumping-Jacks", "jumping_jacks"),
                                            (" stairs_up ", "stairs_up"), ("T-pose", "t_pose")])
def test_kind_spellings(spelling, kind):
    if kind not in EXPECTED_KINDS:
        with pytest.raises(InputError):
            normalise_kind(spelling)
    else:
        assert normalise_kind(spelling) == kind


def test_unknown_kind_lists_the_known_ones():
    with pytest.raises(InputError) as err:
        generate_motion("moonwalk")
    assert err.value.field == "kind"
    assert err.value.source is None
    for kind in GENERATED_KINDS:
        assert kind in err.value.reason


@pytest.mark.parametrize("kwargs, field", [
    ({"seconds": 0.0}, "seconds"), ({"seconds": -1.0}, "seconds"), ({"seconds": math.nan}, "seconds"),
    ({"seconds": "ten"}, "seconds"), ({"seconds": 601.0}, "seconds"),
    ({"fps": 0.0}, "fps"), ({"fps": 5.0}, "fps"), ({"fps": math.inf}, "fps"),
    ({"speed": 0.0}, "speed"), ({"speed": 10.0}, "speed"),
    ({"seed": -1}, "seed"), ({"seed": 1.5}, "seed"), ({"seed": True}, "seed"),
    ({"height_m": 0.2}, "height_m"), ({"height_m": 3.0}, "height_m"),
    ({"stride_m": 5.0}, "stride_m"), ({"stride_m": 0.0}, "stride_m"), ({"stride_m": math.nan}, "stride_m"),
])
def test_bad_numbers_are_input_errors(kwargs, field):
    with pytest.raises(InputError) as err:
        generate_motion("walk", **kwargs)
    assert err.value.field == field


def test_stride_only_where_it_means_something():
    with pytest.raises(InputError) as err:
        generate_motion("squat", seconds=1.0, stride_m=1.2)
    assert err.value.field == "stride_m" and "walk" in err.value.reason
    with pytest.raises(InputError):
        generate_motion("run", seconds=1.0, stride_m=3.5)  # beyond what the joint limits allow
    # Ranges scale with the body: a tall person may take a longer stride.
    generate_motion("walk", seconds=1.0, stride_m=1.7, height_m=1.95)
    with pytest.raises(InputError):
        generate_motion("walk", seconds=1.0, stride_m=1.7)


@pytest.mark.parametrize("fps, seconds", [(60.0, 3.0), (30.0, 2.5), (120.0, 1.0), (25.0, 4.04)])
def test_frames_fps_and_duration(fps, seconds):
    m = generate_motion("walk", seconds=seconds, fps=fps, seed=2)
    assert isinstance(m, MotionSequence)
    assert m.fps == fps
    assert m.num_frames == round(seconds * fps)
    assert m.duration_s == pytest.approx(seconds, abs=0.5 / fps)
    assert m.rotations.shape == (m.num_frames, 24, 3, 3)
    assert m.trans_m.shape == (m.num_frames, 3)


def test_record_fields_and_extras():
    m = generate_motion("stairs_up", seconds=4.0, seed=7)
    assert m.name == "stairs_up_s7" and m.source == "generated:stairs_up" and m.gender == "neutral"
    assert m.rest_joints_m is None and m.betas is None
    t = m.num_frames
    assert m.extras["foot_contact"].shape == (t, 2) and m.extras["foot_contact"].dtype == bool
    assert m.extras["ground_contact"].shape == (t, 2) and m.extras["ground_contact"].dtype == bool
    assert m.extras["ground_height_m"].shape == (t, 2)
    # Planted-flat frames are a subset of the frames with the sole on the ground.
    assert not (m.extras["foot_contact"] & ~m.extras["ground_contact"]).any()
    for key in ("step_heights_m", "step_rise_m", "step_run_m", "stairs_origin_m", "stairs_direction"):
        assert key in m.extras


def test_height_scales_the_body():
    m = generate_motion("stand", seconds=1.0, seed=1, height_m=1.9)
    sk = load_skeleton(height_m=1.9)
    np.testing.assert_allclose(m.rest_joints_m, sk.rest_joints_m)
    assert m.skeleton().stature_m == pytest.approx(1.9, abs=1e-9)
    # Standing on the floor y = 0: the soles sit floor_height below the rest pose.
    assert m.trans_m[0, 1] == pytest.approx(-sk.floor_height_m, abs=0.005)


@pytest.mark.parametrize("kind", GENERATED_KINDS)
def test_rotations_are_valid_and_finite(kind):
    m = generate_motion(kind, seconds=3.0, seed=4)
    r = m.rotations
    assert np.isfinite(r).all() and np.isfinite(m.trans_m).all()
    np.testing.assert_allclose(r @ np.swapaxes(r, -1, -2), np.broadcast_to(np.eye(3), r.shape), atol=1e-9)
    np.testing.assert_allclose(np.linalg.det(r), 1.0, atol=1e-9)


@pytest.mark.parametrize("kind", ["walk", "mixed", "jumping_jacks", "sit_stand"])
def test_same_seed_same_motion(kind):
    a = generate_motion(kind, seconds=6.0, seed=11)
    b = generate_motion(kind, seconds=6.0, seed=11)
    np.testing.assert_array_equal(a.rotations, b.rotations)
    np.testing.assert_array_equal(a.trans_m, b.trans_m)
    assert a.extras.keys() == b.extras.keys()
    for k in a.extras:
        np.testing.assert_array_equal(a.extras[k], b.extras[k])


@pytest.mark.parametrize("kind", [k for k in GENERATED_KINDS if k != "tpose"])
def test_different_seeds_differ(kind):
    a = generate_motion(kind, seconds=4.0, seed=1)
    b = generate_motion(kind, seconds=4.0, seed=2)
    # Different style, heading, choices: the local poses differ, not just where the body stands.
    pose_diff = np.abs(a.rotations[:, 1:] - b.rotations[:, 1:]).max()
    assert pose_diff > 0.05


def test_tpose_is_the_static_rest_pose_for_every_seed():
    floor = load_skeleton().floor_height_m
    for seed in (0, 5):
        m = generate_motion("tpose", seconds=2.0, seed=seed)
        np.testing.assert_allclose(m.rotations, np.broadcast_to(np.eye(3), m.rotations.shape), atol=1e-5)
        assert np.ptp(m.trans_m, axis=0).max() == 0.0
        assert m.trans_m[0, 1] == pytest.approx(-floor, abs=1e-6)
        assert m.extras["foot_contact"].all()


def test_save_and_load_round_trip(tmp_path):
    m = generate_motion("mixed", seconds=12.0, seed=3)
    save_motion(tmp_path / "m.npz", m)
    back = load_motion(tmp_path / "m.npz")
    np.testing.assert_allclose(back.rotations, m.rotations, atol=1e-9)
    np.testing.assert_array_equal(back.trans_m, m.trans_m)
    assert back.name == m.name and back.source == m.source
    for k, v in m.extras.items():
        np.testing.assert_array_equal(back.extras[k], v)


def test_cli_generates_with_hyphenated_kind(tmp_path, capsys):
    from poseaug_stream.cli import main

    out = tmp_path / "side.npz"
    assert main(["motion", "generate", "--kind", "side-step", "--seconds", "2", "--seed", "3", "-o", str(out)]) == 0
    m = load_motion(out)
    assert m.source == "generated:side_step" and m.num_frames == 120
    assert main(["motion", "generate", "--kind", "moonwalk", "-o", str(tmp_path / "x.npz")]) == 2
    assert "known kinds" in capsys.readouterr().err
