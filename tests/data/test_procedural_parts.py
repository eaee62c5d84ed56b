"""Building blocks of the motion generator: curves, foot tracks, stepping, plans, arms."""

from __future__ import annotations

import numpy as np
import pytest

from poseaug_stream.body.kinematics import forward_kinematics
from poseaug_stream.body.skeleton import load_skeleton
from poseaug_stream.data.procedural import curves
from poseaug_stream.data.procedural.feet import FootGeometry, Step, build_feet_track
from poseaug_stream.data.procedural.gait import (RoutePose, StepParams, arc_poses, gait_times, route_placements,
                                                steps_from_placements)
from poseaug_stream.data.procedural.plan import concatenate, stance_frame, transformed
from poseaug_stream.data.procedural.style import Context, draw_style, kind_rng
from poseaug_stream.data.procedural.upper import ArmPose, upper_body

FPS = 60.0


@pytest.fixture(scope="module")
def skeleton():
    return load_skeleton()


@pytest.fixture(scope="module")
def foot(skeleton):
    return FootGeometry.from_skeleton(skeleton)


def _ctx(skeleton, foot, seconds=6.0, seed=0):
    t = np.arange(int(seconds * FPS)) / FPS
    return Context(t, FPS, skeleton, foot, draw_style(seed, skeleton.scale), kind_rng(seed, "test"))


# --- curves ----------------------------------------------------------------------------------

@pytest.mark.parametrize("f", [curves.minjerk, curves.bump])
def test_minjerk_and_bump_join_c2_at_their_ends(f):
    assert f(np.array(0.0)) == 0.0 and f(np.array(1.0)) == pytest.approx(float(f is curves.minjerk))
    h = 1e-4
    for end in (0.0, 1.0):
        x = end + h * np.arange(-2, 3)
        y = f(x)
        d1 = (y[3] - y[1]) / (2 * h)
        d2 = (y[3] - 2 * y[2] + y[1]) / h**2
        assert abs(d1) < 1e-6 and abs(d2) < 1e-2  # value, slope and curvature continue flat
    assert curves.bump(np.array(0.5)) == 1.0


def test_skewed_window_peaks_where_asked():
    s = np.linspace(0, 1, 1001)
    w = curves.skewed_window(s, 0.2, 1.0, 0.7)
    assert s[np.argmax(w)] == pytest.approx(0.7, abs=0.005) and w.max() == pytest.approx(1.0)
    assert w[s < 0.2].max() == 0.0


def test_keyframes_rest_at_every_key():
    kt, kv = np.array([0.0, 1.0, 2.5, 3.0]), np.array([0.0, 2.0, 2.0, -1.0])
    t = np.linspace(-1, 4, 5001)
    x = curves.keyframes(t, kt, kv)
    np.testing.assert_allclose(np.interp(kt, t, x), kv, atol=1e-9)
    v = np.gradient(x, t)
    assert np.abs(np.interp(kt, t, v)).max() < 0.02
    assert x.min() >= -1.0 - 1e-12 and x.max() <= 2.0 + 1e-12  # no overshoot


def test_smooth_upper_bound_is_a_bound_and_smooth(rng):
    x = np.zeros(600)
    x[100] = 1.0
    x[300:320] = rng.uniform(0.2, 0.5, 20)
    y = curves.smooth_upper_bound(x, 0.05, FPS)
    assert (y >= x - 1e-12).all()
    assert y[:60].max() == 0.0 and y[-100:].max() == 0.0  # untouched away from the peaks
    assert np.abs(np.diff(y, 3)).max() < 0.05


def test_smooth_noise_is_unit_rms_and_frame_rate_free(rng):
    t60 = np.arange(6000) / 60.0
    t30 = np.arange(3000) / 30.0
    a = curves.smooth_noise(t60, np.random.default_rng(3), 4)
    b = curves.smooth_noise(t30, np.random.default_rng(3), 4)
    np.testing.assert_allclose(a[::2], b, atol=1e-12)
    assert np.sqrt(np.mean(a**2, axis=0)) == pytest.approx(np.ones(4), abs=0.25)


# --- feet ------------------------------------------------------------------------------------

def test_stance_is_planted_and_swing_joins_smoothly(skeleton, foot):
    t = np.arange(240) / FPS
    left = [Step(0, np.array([0.09, 0.0]), 0.0, 0.0, -np.inf, 1.0),
            Step(0, np.array([0.09, 0.7]), 0.0, 0.0, 1.8, np.inf, 0.06, np.radians(35), -np.radians(20),
                 roll=(0.3, 0.85))]
    right = [Step(1, np.array([-0.09, 0.0]), 0.0, 0.0, -np.inf, np.inf)]
    track = build_feet_track(left + right, t, foot)
    c = track.contact[:, 0]
    assert c[t <= 1.0].all() and c[t >= 1.8].all() and not c[(t > 1.0) & (t < 1.8)].any()
    assert not (track.contact & ~track.grounded).any()
    flat_y = foot.ankle_height_m[0]
    np.testing.assert_allclose(track.ankle_m[t <= 1.0, 0], [[0.09, flat_y, 0.0]] * int((t <= 1.0).sum()))
    np.testing.assert_allclose(track.ankle_m[t >= 1.8, 0, 2], 0.7)
    # Smooth through lift-off and landing: the foot leaves and arrives at rest, no jumps.
    vel = np.linalg.norm(np.diff(track.ankle_m[:, 0], axis=0), axis=1) * FPS
    for event in (1.0, 1.8):
        i = int(round(event * FPS))
        assert vel[i - 1: i + 1].max() < 0.05
    assert np.abs(np.diff(track.ankle_m[:, 0], 2, axis=0)).max() * FPS**2 < 100.0
    # While rolling on the ball after lift-off the ball of the foot stays put (toes on the ground).
    rolling = (t > 1.0) & track.grounded[:, 0] & (t < 1.4)
    ball = track.ankle_m[rolling, 0] + np.einsum("tij,j->ti", track.rot[rolling, 0], foot.ball_m[0])
    assert rolling.sum() > 5
    assert np.abs(ball - ball[0]).max() < 0.01
    assert track.pitch[rolling, 0].max() > np.radians(10)


def test_bad_step_timing_is_refused(foot):
    t = np.arange(60) / FPS
    steps = [Step(0, np.zeros(2), 0.0, 0.0, -np.inf, 0.5), Step(0, np.ones(2), 0.0, 0.0, 0.4, np.inf),
             Step(1, np.zeros(2), 0.0, 0.0, -np.inf, np.inf)]
    with pytest.raises(ValueError):
        build_feet_track(steps, t, foot)


# --- stepping --------------------------------------------------------------------------------

def test_gait_times_give_double_support_or_flight():
    sides = np.array([0, 1, 0, 1, 0])
    for duty, overlap in ((0.6, True), (0.3, False)):
        land, swing = gait_times(1.0, np.full(5, 0.5), np.full(5, duty), sides)
        np.testing.assert_allclose(np.diff(land), 0.5)
        lift = land - swing  # when the foot that lands here left its last placement
        # did the other foot land before this one lifted?
        assert ((lift[2:] > land[1:-1]) == overlap).all()


def test_route_ends_in_the_canonical_stance(skeleton, foot):
    ctx = _ctx(skeleton, foot)
    p = StepParams(0.55, 0.32, 0.05, roll=(0.28, 0.88))
    poses = arc_poses(np.zeros(2), 0.0, 0.6, np.inf, 0.0, 6.0, first=0.5)
    assert np.linalg.norm(poses[0][0]) == pytest.approx(0.3, rel=0.1)  # a short first step
    assert np.linalg.norm(poses[-1][0]) == pytest.approx(6.0)
    route = [RoutePose(i % 2, xz, h, p, width_m=0.16) for i, (xz, h) in enumerate(poses)]
    placements = route_placements(ctx, route, 0.6, ctx.duration_s - 0.6)
    assert 4 <= len(placements) < len(poses) + 1
    assert placements[-1].t_land <= ctx.duration_s - 0.6
    last, close = placements[-2], placements[-1]
    centre = 0.5 * (last.xz + close.xz)
    for pl in (last, close):
        np.testing.assert_allclose(pl.xz, foot.stance_xz(centre, 0.0, pl.side), atol=1e-9)
    steps = steps_from_placements(ctx, np.zeros(2), 0.0, 0.0, placements)
    track = build_feet_track(steps, ctx.t, foot)
    assert track.contact[-1].all() and track.contact[0].all()


def test_arc_turns_by_the_angle():
    poses = arc_poses(np.zeros(2), 0.3, 0.6, 2.0, np.pi / 2)
    assert poses[-1][1] == pytest.approx(0.3 + np.pi / 2)
    radius = np.linalg.norm(np.array([p[0] for p in poses]) - (2.0 * np.array([np.cos(0.3), -np.sin(0.3)])), axis=1)
    np.testing.assert_allclose(radius, 2.0, atol=1e-9)


# --- plans -----------------------------------------------------------------------------------

def test_transform_and_concatenate_keep_the_seam(skeleton, foot):
    from poseaug_stream.data.procedural.in_place import stand

    a = stand(_ctx(skeleton, foot, 2.0, 1))
    b = stand(_ctx(skeleton, foot, 2.0, 2))
    end, h_end = stance_frame(a, a.num_frames - 1)
    moved = transformed(b, 0.7, np.array([1.0, 0.3, -2.0]))
    start, h_start = stance_frame(moved, 0)
    np.testing.assert_allclose(start, stance_frame(b, 0)[0] @ np.array(
        [[np.cos(0.7), 0, -np.sin(0.7)], [0, 1, 0], [np.sin(0.7), 0, np.cos(0.7)]]) + [1.0, 0.3, -2.0], atol=1e-9)
    assert h_start == pytest.approx(h_end + 0.7, abs=1e-9)
    both = concatenate([a, moved])
    assert both.num_frames == a.num_frames + b.num_frames
    assert both.feet.contact.shape == (both.num_frames, 2)


# --- arms ------------------------------------------------------------------------------------

def test_relaxed_arms_hang_at_the_style_angle_and_mirror(skeleton):
    hang = np.radians(12.0)
    arm = ArmPose.relaxed(1, hang, 0.0)
    local = upper_body(1, arm, arm, np.zeros(1), np.zeros(1), np.zeros(1))
    _, joints = forward_kinematics(local, np.zeros((1, 3)), skeleton)
    rest = skeleton.rest_joints_m
    for shoulder, elbow, sign in ((16, 18, 1.0), (17, 19, -1.0)):
        d = joints[0, elbow] - joints[0, shoulder]
        r = rest[elbow] - rest[shoulder]
        droop = np.degrees(np.arctan2(-r[1], sign * r[0]))  # the SMPL T-pose arm slopes down a little
        assert np.degrees(np.arctan2(sign * d[0], -d[1])) == pytest.approx(12.0 - droop, abs=0.3)


def test_raising_plane_turns_a_sideways_raise_forwards(skeleton):
    arm = ArmPose.relaxed(2, 0.0, 0.0)
    arm.abd = np.array([np.pi / 2, np.pi / 2])
    arm.plane = np.array([0.0, np.pi / 2])
    local = upper_body(2, arm, arm, np.zeros(2), np.zeros(2), np.zeros(2))
    _, joints = forward_kinematics(local, np.zeros((2, 3)), skeleton)
    d = joints[:, 20] - joints[:, 16]
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    assert d[0] @ [1, 0, 0] > 0.99  # sideways = T-pose
    assert d[1] @ [0, 0, 1] > 0.99  # forwards
