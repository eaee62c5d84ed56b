"""Is the generated motion physically plausible? Planted feet, no floor penetration, human joint
limits, low jitter, and each kind doing what it says (numbers in cm, degrees, m/s^3)."""

from __future__ import annotations

import time

import numpy as np
import pytest

from poseaug_stream.body.limits import joint_limit_violations
from poseaug_stream.body.skeleton import JOINT_NAMES, load_skeleton
from poseaug_stream.data.procedural import GENERATED_KINDS, generate_motion
from poseaug_stream.data.procedural.feet import FootGeometry, sole_points_m
from poseaug_stream.data.procedural.sit import HIP_ABOVE_SEAT_M

SECONDS = 10.0
SEEDS = (0, 1)
FEET_JOINTS = ((7, 10), (8, 11))  # (ankle, toe) of the left and right foot
# Regression bounds on joint jitter (third derivative of joint positions): (mean, 99th
# percentile) in m/s^3, ~1.5x what the generator gives today for seeds 0 and 1. Mocap of real
# people has a mean jitter of the same order (~50-150 m/s^3 walking).
JITTER_BOUNDS = {
    "walk": (210, 2500), "run": (500, 5000), "turn": (200, 2500), "side_step": (200, 5000), "squat": (45, 900),
    "jumping_jacks": (450, 4500), "arm_raise": (5, 60), "wave": (35, 750), "stairs_up": (150, 1400),
    "stairs_down": (150, 1400), "sit_stand": (8, 80), "stand": (3, 40), "tpose": (1e-6, 1e-6), "mixed": (300, 3600),
}


class Generated:
    """One generated clip with its forward kinematics and generation time."""

    def __init__(self, kind: str, seed: int, **kwargs):
        t0 = time.perf_counter()
        self.motion = generate_motion(kind, seconds=kwargs.pop("seconds", SECONDS), seed=seed, **kwargs)
        self.seconds_taken = time.perf_counter() - t0
        self.glob, self.joints = self.motion.forward_kinematics()
        self.foot = FootGeometry.from_skeleton(self.motion.skeleton())
        self.soles = sole_points_m(self.joints, self.glob, self.foot)  # (T, 2, 3 points, 3)


_CACHE: dict[tuple, Generated] = {}


def clip(kind: str, seed: int = 0, **kwargs) -> Generated:
    key = (kind, seed, tuple(sorted(kwargs.items())))
    if key not in _CACHE:
        _CACHE[key] = Generated(kind, seed, **kwargs)
    return _CACHE[key]


def stance_slip_cm(g: Generated) -> float:
    """Largest horizontal drift (cm) of an ankle or toe joint from where its planted stance began."""
    worst = 0.0
    contact = g.motion.extras["foot_contact"]
    for side, joints in enumerate(FEET_JOINTS):
        c = np.concatenate([[0], contact[:, side].astype(np.int8), [0]])
        for a, b in zip(np.flatnonzero(np.diff(c) == 1), np.flatnonzero(np.diff(c) == -1)):
            for j in joints:
                p = g.joints[a:b, j][:, [0, 2]]
                worst = max(worst, float(np.linalg.norm(p - p[0], axis=1).max()))
    return 100.0 * worst


def stairs_height(m, points: np.ndarray) -> np.ndarray:
    """Surface height of the staircase in ``m.extras`` under world points (..., 3)."""
    origin, direction = m.extras["stairs_origin_m"], m.extras["stairs_direction"]
    levels, run = m.extras["step_heights_m"], float(m.extras["step_run_m"])
    along = (points - origin) @ direction
    return levels[np.clip(np.floor(along / run).astype(int) + 1, 0, levels.size - 1)]


def penetration_cm(g: Generated) -> float:
    """Deepest point (cm, > 0 = below) of a heel, ball or toe tip under the surface beneath it."""
    m = g.motion
    if "stairs_origin_m" in m.extras:
        surface = stairs_height(m, g.soles)
    else:
        surface = m.extras["ground_height_m"][:, :, None]
    return float(100.0 * np.max(surface - g.soles[..., 1]))


def jitter(g: Generated) -> np.ndarray:
    return np.linalg.norm(np.diff(g.joints, n=3, axis=0), axis=-1) * g.motion.fps**3


def pelvis(g: Generated) -> np.ndarray:
    return g.joints[:, 0]


# --- every kind -----------------------------------------------------------------------------

@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("kind", GENERATED_KINDS)
def test_planted_feet_do_not_slip(kind, seed):
    assert stance_slip_cm(clip(kind, seed)) < 2.0


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("kind", GENERATED_KINDS)
def test_feet_do_not_sink_into_floor_or_steps(kind, seed):
    assert penetration_cm(clip(kind, seed)) < 1.0


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("kind", GENERATED_KINDS)
def test_joint_angles_within_human_limits(kind, seed):
    assert joint_limit_violations(clip(kind, seed).motion) == {}


@pytest.mark.parametrize("kind", GENERATED_KINDS)
def test_low_jitter(kind):
    mean_bound, p99_bound = JITTER_BOUNDS[kind]
    for seed in SEEDS:
        j = jitter(clip(kind, seed))
        assert j.mean() <= mean_bound, f"{kind} seed {seed}: mean jitter {j.mean():.1f} m/s^3"
        assert np.percentile(j, 99) <= p99_bound


@pytest.mark.parametrize("kind", GENERATED_KINDS)
def test_ten_seconds_generate_well_under_a_second(kind):
    assert clip(kind, 0).seconds_taken < 1.0


@pytest.mark.parametrize("kind", GENERATED_KINDS)
def test_starts_and_ends_standing_still(kind):
    # Every kind begins and ends in the standing pose, so kinds chain (mixed) without a seam.
    # Only the small postural noise of the arms and head is left moving.
    g = clip(kind, 0)
    speed = np.linalg.norm(np.diff(g.joints, axis=0), axis=-1) * g.motion.fps
    planted = speed[:, [0, 7, 8, 10, 11]]
    assert planted[:3].max() < 0.005 and planted[-3:].max() < 0.005
    assert speed[:3].max() < 0.15 and speed[-3:].max() < 0.15
    assert g.motion.extras["foot_contact"][[0, -1]].all()


# --- stepping kinds --------------------------------------------------------------------------

def test_walk_travels_stride_times_strides():
    g = clip("walk", 0, stride_m=1.2)
    m = g.motion
    pos, sides = m.extras["footstep_positions_m"], m.extras["footstep_sides"]
    assert (np.diff(sides) != 0).all()  # feet alternate
    steps = np.linalg.norm(np.diff(pos[:, [0, 2]], axis=0), axis=1)
    # Steady steps are half a stride; the first and the last two are shorter (start, stop).
    np.testing.assert_allclose(steps[1:-2], 0.6, atol=0.04)
    travel = np.linalg.norm(pelvis(g)[-1, [0, 2]] - pelvis(g)[0, [0, 2]])
    n_steps = len(steps)
    assert travel == pytest.approx(steps.sum() - 0.5 * steps[0], rel=0.08)
    assert travel == pytest.approx(1.2 / 2 * (n_steps - 2), rel=0.1)
    # cadence ~1.8 steps/s for a typical adult
    cadence = 1.0 / np.median(np.diff(m.extras["footstep_land_s"]))
    assert 1.6 < cadence < 2.0


def test_walk_pelvis_bobs_a_few_centimetres():
    g = clip("walk", 1)
    y = pelvis(g)[:, 1]
    mid = y[int(3 * g.motion.fps): int(7 * g.motion.fps)]
    stand = y[0]
    assert 0.01 < np.ptp(mid) < 0.06
    assert 0.02 < stand - mid.min() < 0.10


def test_run_has_flight_and_long_strides():
    m = clip("run", 0).motion
    airborne = ~m.extras["ground_contact"].any(axis=1)
    assert airborne.mean() > 0.05
    pos = m.extras["footstep_positions_m"]
    steps = np.linalg.norm(np.diff(pos[:, [0, 2]], axis=0), axis=1)
    assert steps.max() == pytest.approx(float(m.extras["stride_m"]) / 2, rel=0.06)
    assert not airborne[: int(0.5 * m.fps)].any()  # starts from standing


def test_turn_changes_heading_a_lot():
    g = clip("turn", 0)
    fwd = g.glob[:, 0, :, 2]
    heading = np.unwrap(np.arctan2(fwd[:, 0], fwd[:, 2]))
    assert np.abs(np.diff(heading)).sum() > np.radians(150)


def test_side_step_moves_sideways_facing_the_same_way():
    g = clip("side_step", 0)
    fwd = g.glob[:, 0, :, 2]
    heading = np.arctan2(fwd[:, 0], fwd[:, 2])
    assert np.degrees(np.ptp(np.unwrap(heading))) < 15
    left = np.stack([np.cos(heading[0]), -np.sin(heading[0])])
    lateral = (pelvis(g)[:, [0, 2]] - pelvis(g)[0, [0, 2]]) @ left
    assert np.ptp(lateral) > float(g.motion.extras["side_step_m"])


@pytest.mark.parametrize("kind", ["stairs_up", "stairs_down"])
def test_stairs_rise_by_the_steps_climbed(kind):
    g = clip(kind, 0)
    m = g.motion
    levels, rise, run = m.extras["step_heights_m"], float(m.extras["step_rise_m"]), float(m.extras["step_run_m"])
    n = levels.size - 1
    assert 0.15 <= rise <= 0.18 and 0.27 <= run <= 0.31 and n >= 8
    sign = 1.0 if kind == "stairs_up" else -1.0
    np.testing.assert_allclose(np.diff(levels), sign * rise)
    assert levels.min() == 0.0  # the floor
    climbed = m.trans_m[-1, 1] - m.trans_m[0, 1]
    assert climbed == pytest.approx(sign * n * rise, abs=0.01)
    # Planted feet stand wholly on one tread: heel, ball and tip on the surface under them.
    contact = m.extras["foot_contact"]
    on = stairs_height(m, g.soles)[contact]
    np.testing.assert_allclose(g.soles[contact][..., 1], on, atol=0.005)


def test_stairs_geometry_follows_stride():
    m = generate_motion("stairs_up", seconds=6.0, seed=2, stride_m=0.6)
    assert float(m.extras["step_run_m"]) == pytest.approx(0.3)


# --- on the spot -----------------------------------------------------------------------------

def test_stand_keeps_feet_planted_and_sways_a_little():
    g = clip("stand", 0)
    assert g.motion.extras["foot_contact"].all()
    p = pelvis(g)
    assert 0.003 < np.linalg.norm(p[:, [0, 2]] - p[0, [0, 2]], axis=1).max() < 0.06


def test_squat_goes_deep_with_bent_knees():
    g = clip("squat", 0)
    drop = pelvis(g)[0, 1] - pelvis(g)[:, 1].min()
    assert 0.2 < drop < 0.45
    from poseaug_stream.body.limits import swing_twist
    knee_deg = np.degrees(swing_twist(g.motion.rotations[:, 4], np.array([1.0, 0.0, 0.0]))[0])
    assert knee_deg.max() > 80


def test_jumping_jacks_fly_and_raise_the_arms():
    g = clip("jumping_jacks", 0)
    airborne = ~g.motion.extras["ground_contact"].any(axis=1)
    assert airborne.mean() > 0.1
    wrists_up = (g.joints[:, [20, 21], 1] > g.joints[:, [15], 1]).all(axis=1)
    assert wrists_up.mean() > 0.2
    feet_apart = g.joints[:, 7, 0] - g.joints[:, 8, 0]
    assert np.ptp(np.abs(feet_apart)) > 0.25


def test_arm_raise_lifts_the_wrists_above_the_shoulders():
    g = clip("arm_raise", 0)
    up = g.joints[:, [20, 21], 1] > g.joints[:, [16, 17], 1]
    assert up.any(axis=0).any() and up.mean() > 0.1


def test_wave_raises_one_hand_and_moves_it():
    g = clip("wave", 0)
    j = g.joints
    above = j[:, [20, 21], 1] > j[:, [15], 1]
    side = int(np.argmax(above.sum(axis=0)))
    assert above[:, side].mean() > 0.3 and above[:, 1 - side].mean() == 0.0
    hand = j[above[:, side], 20 + side]
    assert np.ptp(hand[:, 0]) > 0.08 or np.ptp(hand[:, 2]) > 0.08  # side to side


def test_sit_stand_sits_on_the_seat():
    g = clip("sit_stand", 0)
    m = g.motion
    seated = m.extras["seated"]
    assert 0.1 < seated.mean() < 0.9
    seat = float(m.extras["chair_seat_height_m"])
    hips = g.joints[:, [1, 2], 1].mean(axis=1)
    np.testing.assert_allclose(hips[seated], seat + HIP_ABOVE_SEAT_M, atol=0.015)
    assert hips.min() > seat + HIP_ABOVE_SEAT_M - 0.02  # never through the chair
    assert m.extras["foot_contact"].all()


# --- mixed -----------------------------------------------------------------------------------

def test_mixed_chains_kinds_without_seams():
    g = clip("mixed", 4, seconds=60.0)
    m = g.motion
    kinds = list(m.extras["segment_kinds"])
    starts = m.extras["segment_start_frame"]
    assert len(kinds) >= 6 and len(set(kinds)) >= 4
    assert all(k in GENERATED_KINDS and k not in ("mixed", "tpose") for k in kinds)
    assert starts[0] == 0 and (np.diff(starts) > 0).all()
    index = m.extras["segment_kind_index"]
    assert index.shape == (m.num_frames,)
    assert [GENERATED_KINDS[i] for i in index[starts]] == kinds
    acc = np.linalg.norm(np.diff(g.joints, n=2, axis=0), axis=-1).max(axis=1) * m.fps**2
    for s in starts[1:]:
        assert acc[s - 3: s + 3].max() < 5.0  # m/s^2: both sides of a seam are standing still
    assert stance_slip_cm(g) < 2.0 and penetration_cm(g) < 1.0
    assert joint_limit_violations(m) == {}


def test_mixed_varies_with_the_seed():
    a, b = (clip("mixed", s, seconds=60.0).motion for s in (4, 5))
    assert list(a.extras["segment_kinds"]) != list(b.extras["segment_kinds"])


# --- bodies and tempi ------------------------------------------------------------------------

@pytest.mark.parametrize("height", [1.5, 1.9])
@pytest.mark.parametrize("kind", ["walk", "stairs_up", "jumping_jacks"])
def test_other_body_heights(kind, height):
    g = clip(kind, 2, height_m=height)
    assert g.motion.skeleton().stature_m == pytest.approx(height, abs=1e-6)
    assert g.motion.trans_m[0, 1] == pytest.approx(-load_skeleton(height_m=height).floor_height_m, abs=0.005)
    assert stance_slip_cm(g) < 2.0 and penetration_cm(g) < 1.0
    assert joint_limit_violations(g.motion) == {}


@pytest.mark.parametrize("speed", [0.6, 1.4])
def test_walk_tempo_follows_speed(speed):
    base = clip("walk", 3).motion
    other = clip("walk", 3, speed=speed).motion
    cadence = [1.0 / np.median(np.diff(m.extras["footstep_land_s"])) for m in (base, other)]
    assert cadence[1] / cadence[0] == pytest.approx(speed**0.6, rel=0.08)
    assert joint_limit_violations(other) == {}


def test_joint_names_cover_the_checked_joints():
    assert JOINT_NAMES[7] == "left_ankle" and JOINT_NAMES[10] == "left_foot" and JOINT_NAMES[15] == "head"
