"""Kinds done on the spot: stand, tpose, squat, jumping_jacks, arm_raise, wave.

Each starts and ends in the canonical standing pose (the SMPL rest legs, relaxed arms), so the
kinds chain. Moves between poses follow minimum-jerk keyframes with seeded timing and amplitude;
repetition times scale with ``1 / speed``. Angles in radians, lengths in metres (scaled).
"""

from __future__ import annotations

import numpy as np

from poseaug_stream.data.procedural.curves import envelope, gaussian_smooth, keyframes, smooth_noise
from poseaug_stream.data.procedural.feet import Step, build_feet_track
from poseaug_stream.data.procedural.gait import Placement, canonical, steps_from_placements
from poseaug_stream.data.procedural.pelvis import (forward_of, heading_from_feet, left_of, pelvis_height,
                                                  pelvis_rotation, pelvis_xz_from_feet)
from poseaug_stream.data.procedural.plan import BodyPlan
from poseaug_stream.data.procedural.style import Context
from poseaug_stream.data.procedural.upper import ArmPose, upper_body

EASE_S = 0.8  # standing still -> moving at the start, and back at the end


def standing_plan(ctx: Context, steps: list[Step], left: ArmPose, right: ArmPose, *, forward=0.0, lateral=0.0,
                  down=0.0, tilt=0.0, roll=0.0, yaw=0.0, spine_flex=0.0, spine_lateral=0.0, spine_twist=0.0,
                  gaze_yaw=0.0, gaze_pitch=0.0, knee_out=None, sway=0.3, noise=1.0) -> BodyPlan:
    """A plan whose pelvis follows the feet of ``steps`` and is then moved by body-frame offsets
    (``forward``, ``lateral`` to the left, ``down``; each a scalar or (T,)); angles are added to
    the pelvis (``tilt``, ``roll``, ``yaw``), the style's posture (``spine_*``) and the gaze."""
    t, fps, st, n = ctx.t, ctx.fps, ctx.style, ctx.num_frames
    feet = build_feet_track(steps, t, ctx.foot)
    heading = heading_from_feet(feet, fps)
    xz = pelvis_xz_from_feet(feet, heading, ctx.foot, fps, sway=sway)
    b = np.broadcast_to
    xz = xz + b(forward, (n,))[:, None] * forward_of(heading) + b(lateral, (n,))[:, None] * left_of(heading)
    y = pelvis_height(feet, ctx.foot, fps) - b(down, (n,))
    pelvis = np.stack([xz[:, 0], y, xz[:, 1]], axis=1)
    rot = pelvis_rotation(heading, yaw=yaw, tilt=tilt, roll=roll)
    upper = upper_body(n, left, right, spine_flex=st.posture_rad + b(spine_flex, (n,)),
                       spine_lateral=b(spine_lateral, (n,)), spine_twist=b(spine_twist, (n,)))
    return BodyPlan(pelvis, rot, feet, upper, heading + b(gaze_yaw, (n,)),
                    st.head_pitch_rad + b(gaze_pitch, (n,)).copy(), np.zeros((n, 2)),
                    knee_out_rad=None if knee_out is None else b(knee_out, (n,)).copy(), noise=noise)


def _still_feet(ctx: Context) -> list[Step]:
    return steps_from_placements(ctx, np.zeros(2), 0.0, 0.0, [])


def _holds(ctx: Context, values: tuple[float, float], hold_s: tuple[float, float], move_s: tuple[float, float],
           start: float, stop: float) -> tuple[np.ndarray, np.ndarray]:
    """Random keyframes: rest at 0 until ``start``, then moves to uniform ``values`` held for
    ``hold_s``, each move taking ``move_s``; back at 0 by ``stop``."""
    rng = ctx.rng
    kt, kv = [0.0, start], [0.0, 0.0]
    t = start
    while True:
        move, hold = rng.uniform(*move_s), rng.uniform(*hold_s)
        if t + 2 * move + hold > stop:
            break
        kt += [t + move, t + move + hold]
        v = rng.uniform(*values)
        kv += [v, v]
        t += move + hold
    kt += [max(stop, t + 0.1), max(stop, t + 0.1) + 1.0]
    kv += [0.0, 0.0]
    return np.array(kt), np.array(kv)


def stand(ctx: Context) -> BodyPlan:
    """Standing: postural sway, slow weight shifts between the feet, looking around and the
    occasional small arm gesture; the feet stay planted."""
    st, s, rng, t = ctx.style, ctx.scale, ctx.rng, ctx.t
    dur = ctx.duration_s
    env = envelope(t, 0.0, dur, EASE_S)
    sway = smooth_noise(t, rng, 2, band_hz=(0.05, 0.35)) * np.array([0.008, 0.006]) * s * env[:, None]
    kt, kv = _holds(ctx, (-0.035 * s, 0.035 * s), (1.5, 4.0), (0.8, 1.5), 0.4, dur - 0.4)
    shift = keyframes(t, kt, kv) * env
    gt, gv = _holds(ctx, (-0.6, 0.6), (0.8, 2.5), (0.5, 1.0), 0.3, dur - 0.3)
    gaze_yaw = keyframes(t, gt, gv) * env
    pt, pv = _holds(ctx, (-0.12, 0.25), (0.8, 2.5), (0.5, 1.0), 0.3, dur - 0.3)
    gaze_pitch = keyframes(t, pt, pv) * env
    left = ArmPose.relaxed(ctx.num_frames, st.arm_hang_rad, st.elbow_rad)
    right = ArmPose.relaxed(ctx.num_frames, st.arm_hang_rad, st.elbow_rad)
    for arm in (left, right):
        at, av = _holds(ctx, (0.0, 1.0), (0.6, 2.0), (0.5, 0.9), 1.0 + rng.uniform(0, 2), dur - 0.6)
        # Keep roughly one gesture in three holds: weaker holds are just relaxed arms.
        g = keyframes(t, at, np.where(av > 0.65, (av - 0.65) / 0.35, 0.0))
        arm.flex = arm.flex + np.radians(35.0) * g
        arm.elbow = arm.elbow + np.radians(70.0) * g
        arm.twist = arm.twist + np.radians(20.0) * g
    roll = np.radians(3.0) * shift / (0.035 * s)
    return standing_plan(ctx, _still_feet(ctx), left, right, forward=sway[:, 1], lateral=sway[:, 0] + shift,
                         roll=roll, spine_lateral=-0.6 * roll, spine_twist=0.3 * gaze_yaw, gaze_yaw=gaze_yaw,
                         gaze_pitch=gaze_pitch, sway=0.0)


def tpose(ctx: Context) -> BodyPlan:
    """The static calibration T-pose: the SMPL rest pose on the floor, facing +Z, arms horizontal."""
    n = ctx.num_frames
    steps = _still_feet(ctx)
    feet = build_feet_track(steps, ctx.t, ctx.foot)
    pelvis = np.broadcast_to(ctx.foot.stance_pelvis_m, (n, 3)).copy()
    eye = np.tile(np.eye(3), (n, 1, 1))
    upper = np.tile(np.eye(3), (n, 24, 1, 1))
    return BodyPlan(pelvis, eye, feet, upper, np.zeros(n), np.zeros(n), np.zeros((n, 2)), noise=0.0)


def _side_steps(ctx: Context, t_out: float, t_in: float, half_width: float, toe_out: float,
                step_s: float, clearance: float, **swing) -> list[Step]:
    """Both feet step out sideways to ``half_width`` either side of the centre (left first) at
    ``t_out`` and back to the canonical stance at ``t_in``."""
    placements = []
    for side, t0 in ((0, t_out), (1, t_out + step_s)):
        sign = 1.0 if side == 0 else -1.0
        xz = np.array([sign * half_width, ctx.foot.stance_ankles_m[side, 2]])
        placements.append(Placement(side, xz, sign * toe_out, 0.0, t0 + step_s, 0.8 * step_s, clearance, **swing))
    for side, t0 in ((0, t_in), (1, t_in + step_s)):
        xz, yaw = canonical(ctx, side, np.zeros(2), 0.0)
        placements.append(Placement(side, xz, yaw, 0.0, t0 + step_s, 0.8 * step_s, clearance, **swing))
    return steps_from_placements(ctx, np.zeros(2), 0.0, 0.0, placements)


def squat(ctx: Context) -> BodyPlan:
    """Squats: step the feet apart and turned out, then repeated squats (hips back and down,
    trunk leaning, arms forward for balance, knees over the toes), then step back."""
    st, s, rng, t = ctx.style, ctx.scale, ctx.rng, ctx.t
    dur, sp = ctx.duration_s, ctx.speed
    width = rng.uniform(0.15, 0.19) * s
    toe_out = np.radians(rng.uniform(6.0, 14.0))
    step_s = 0.55 / np.sqrt(sp)
    t_out, t_in = 0.5, dur - 0.6 - 2.0 * step_s
    if t_in - t_out > 2.2 * step_s + 3.0 / sp:
        steps = _side_steps(ctx, t_out, t_in, width, toe_out, step_s, 0.04 * s, pitch_off=np.radians(8.0))
        spread = np.clip(gaussian_smooth((t > t_out + step_s) & (t < t_in + step_s), 0.25, ctx.fps), 0.0, 1.0)
        t_first = t_out + 2.2 * step_s
    else:  # too short to step out and back as well: squat in the standing stance
        steps, spread, t_first, t_in = _still_feet(ctx), np.zeros(t.size), 0.4, dur - 0.4
    depth = rng.uniform(0.25, 0.34) * s
    kt, kv = [0.0, t_first], [0.0, 0.0]
    tk = kt[-1]
    while True:
        down, bottom, up, top = (rng.uniform(1.0, 1.4) / sp, rng.uniform(0.1, 0.5) / sp, rng.uniform(0.9, 1.2) / sp,
                                 rng.uniform(0.3, 0.8) / sp)
        if tk + down + bottom + up > t_in - 0.1:
            break
        kt += [tk + down, tk + down + bottom, tk + down + bottom + up, tk + down + bottom + up + top]
        d = rng.uniform(0.85, 1.0)
        kv += [d, d, 0.0, 0.0]
        tk = kt[-1]
    kt += [t_in + 5.0]
    kv += [0.0]
    u = keyframes(t, np.array(kt), np.array(kv))
    n = ctx.num_frames
    # Arms reach forward to balance the hips going back.
    arms_fwd = rng.uniform(0.6, 1.4)
    arm = ArmPose.relaxed(n, st.arm_hang_rad, st.elbow_rad).plus(flex=arms_fwd * u, elbow=np.radians(15.0) * u,
                                                                  abd=-0.5 * st.arm_hang_rad * u)
    # Hips back by about half the depth keeps the shins at ~30 deg and the weight over the feet.
    return standing_plan(ctx, steps, arm, arm, forward=-0.55 * depth * u, down=depth * u,
                         tilt=np.radians(28.0) * u, spine_flex=np.radians(18.0) * u,
                         gaze_pitch=np.radians(8.0) * u, knee_out=0.3 * toe_out * spread, sway=0.0)


def jumping_jacks(ctx: Context) -> BodyPlan:
    """Jumping jacks: hop the feet apart with the arms swinging up overhead, hop back together
    with the arms down; landing on the balls of the feet with the knees giving."""
    st, s, rng, t = ctx.style, ctx.scale, ctx.rng, ctx.t
    dur, sp = ctx.duration_s, ctx.speed
    half = rng.uniform(0.24, 0.34) * s
    toe_out = np.radians(rng.uniform(8.0, 15.0))
    ground_s, flight_s = 0.32 / sp, 0.24 / np.sqrt(sp)
    placements = []

    def jump(t_land: float, apart: bool) -> None:
        for side in (0, 1):
            sign = 1.0 if side == 0 else -1.0
            if apart:
                xz, yaw = np.array([sign * half, ctx.foot.stance_ankles_m[side, 2]]), sign * toe_out
            else:
                xz, yaw = canonical(ctx, side, np.zeros(2), 0.0)
            placements.append(Placement(side, xz, yaw, 0.0, t_land, flight_s + 0.18 / sp, 0.05 * s * st.clearance,
                                        np.radians(25.0), np.radians(15.0), peak=0.45, roll=(0.35, 0.7)))

    # Hops in pairs (apart, together) while a pair still fits before the end.
    tk = 0.7
    while tk + 2 * flight_s + ground_s * 1.1 < dur - 0.7:
        for apart in (True, False):
            tk += flight_s
            jump(tk, apart)
            tk += ground_s * rng.uniform(0.9, 1.1)
    steps = steps_from_placements(ctx, np.zeros(2), 0.0, 0.0, placements)
    feet = build_feet_track(steps, t, ctx.foot)
    sep = feet.ankle_m[:, 0, 0] - feet.ankle_m[:, 1, 0]
    rest_sep = ctx.foot.stance_ankles_m[0, 0] - ctx.foot.stance_ankles_m[1, 0]
    spread = np.clip((sep - rest_sep) / (2 * half - rest_sep), 0.0, 1.0)
    arms = np.interp(t + 0.08, t, gaussian_smooth(spread, 0.1, ctx.fps))  # the arms lead a little
    # The body rises in flight and the knees give on landing.
    airborne = gaussian_smooth((~feet.grounded).all(axis=1).astype(float), 0.06, ctx.fps)
    landed = gaussian_smooth(feet.grounded.all(axis=1).astype(float), 0.08, ctx.fps)
    active = envelope(t, 0.5, dur - 0.4, 0.4)
    n = ctx.num_frames
    top = np.radians(rng.uniform(150.0, 170.0))
    arm = ArmPose.relaxed(n, st.arm_hang_rad, st.elbow_rad).plus(
        abd=(top - st.arm_hang_rad) * arms * 0.85, collar_elev=(top - st.arm_hang_rad) * arms * 0.15,
        twist=np.radians(80.0) * arms ** 2, elbow=np.radians(8.0) * arms)
    return standing_plan(ctx, steps, arm, arm, down=(0.06 * s * landed - 0.05 * s * airborne) * active,
                         tilt=np.radians(4.0) * landed * active, spine_flex=np.radians(4.0) * landed * active,
                         knee_out=np.radians(6.0) * spread, sway=0.0)


def arm_raise(ctx: Context) -> BodyPlan:
    """Arm raises: both arms (or one at a time) lifted sideways, forwards or in between, to the
    horizontal or overhead, held, and lowered."""
    st, rng, t = ctx.style, ctx.rng, ctx.t
    dur, sp, n = ctx.duration_s, ctx.speed, ctx.num_frames
    plane = rng.uniform(0.0, 1.0)  # 0 sideways (abduction) .. 1 forwards (flexion), as a fraction of 90 deg
    both = rng.random() < 0.6
    arms = [ArmPose.relaxed(n, st.arm_hang_rad, st.elbow_rad) for _ in range(2)]
    kt, kv = [[0.0, 0.6], [0.0, 0.6]], [[0.0, 0.0], [0.0, 0.0]]
    tk, side = 0.6, int(rng.integers(2))
    while True:
        rise, hold, lower, rest = (rng.uniform(0.9, 1.4) / sp, rng.uniform(0.3, 1.0) / sp, rng.uniform(0.9, 1.4) / sp,
                                   rng.uniform(0.4, 1.0) / sp)
        if tk + rise + hold + lower > dur - 0.6:
            break
        height = rng.uniform(np.radians(80.0), np.radians(165.0))
        for j in ((0, 1) if both else (side,)):
            kt[j] += [tk + rise, tk + rise + hold, tk + rise + hold + lower, tk + rise + hold + lower + rest]
            kv[j] += [height, height, 0.0, 0.0]
        side = 1 - side
        tk += rise + hold + lower + rest
    for arm, at, av in zip(arms, kt, kv):
        at, av = np.array(at + [at[-1] + 10.0]), np.array(av + [0.0])
        lift = keyframes(t, at, av)
        over = np.clip(lift - np.pi / 2, 0.0, None)
        # Above the horizontal the shoulder girdle takes a quarter of the elevation; raised
        # sideways past the horizontal the arm turns out (palm up).
        arm.plane = arm.plane + plane * np.pi / 2
        arm.abd = arm.abd + lift - 0.25 * over
        arm.collar_elev = arm.collar_elev + 0.25 * over
        arm.twist = arm.twist + (1.0 - plane) * 0.9 * np.clip(lift - np.radians(60.0), 0.0, None)
        arm.elbow = arm.elbow - 0.5 * st.elbow_rad * np.minimum(lift, 1.0)
    up = (keyframes(t, np.array(kt[0] + [kt[0][-1] + 10]), np.array(kv[0] + [0.0]))
          + keyframes(t, np.array(kt[1] + [kt[1][-1] + 10]), np.array(kv[1] + [0.0])))
    return standing_plan(ctx, _still_feet(ctx), arms[0], arms[1], spine_flex=-np.radians(2.5) * up,
                         gaze_pitch=-np.radians(3.0) * up, sway=0.0)


def wave(ctx: Context) -> BodyPlan:
    """Waving hello: one arm lifted with the forearm up, waving from the elbow and wrist for a
    few seconds, lowered; repeated after a pause."""
    st, rng, t = ctx.style, ctx.rng, ctx.t
    dur, sp, n = ctx.duration_s, ctx.speed, ctx.num_frames
    side = 1 if st.right_handed else 0
    freq = rng.uniform(1.8, 2.6) * np.sqrt(sp)
    kt, kv = [0.0, 0.4], [0.0, 0.0]
    tk = 0.4
    while True:
        rise, waving = rng.uniform(0.6, 0.9), rng.uniform(1.5, 3.0)
        lower, rest = rng.uniform(0.6, 0.9), rng.uniform(0.6, 1.5)
        if tk + rise + waving + lower > dur - 0.4:
            break
        kt += [tk + rise, tk + rise + waving, tk + rise + waving + lower, tk + rise + waving + lower + rest]
        kv += [1.0, 1.0, 0.0, 0.0]
        tk = kt[-1]
    up = keyframes(t, np.array(kt + [kt[-1] + 10.0]), np.array(kv + [0.0]))
    osc = np.sin(2 * np.pi * freq * t) * up**3  # waving only once the hand is up
    arms = [ArmPose.relaxed(n, st.arm_hang_rad, st.elbow_rad) for _ in range(2)]
    a = arms[side]
    a.abd = a.abd + (np.radians(rng.uniform(95.0, 115.0)) - st.arm_hang_rad) * up
    a.flex = a.flex + np.radians(rng.uniform(15.0, 30.0)) * up
    a.twist = a.twist + np.radians(85.0) * up
    a.collar_elev = a.collar_elev + np.radians(8.0) * up
    a.elbow = a.elbow + (np.radians(rng.uniform(75.0, 95.0)) - st.elbow_rad) * up + np.radians(22.0) * osc
    a.wrist_dev = a.wrist_dev + np.radians(12.0) * osc
    a.wrist_flex = a.wrist_flex - np.radians(15.0) * up
    sign = 1.0 if side == 0 else -1.0
    return standing_plan(ctx, _still_feet(ctx), arms[0], arms[1], spine_lateral=-sign * np.radians(2.0) * up,
                         gaze_yaw=sign * np.radians(rng.uniform(-10.0, 10.0)) * up, sway=0.0)
