"""Walking, running, turning and side-stepping on flat ground.

Typical adult values set the defaults (SMPL mean body, 1.70 m): walking at ~1.8 steps/s with a
1.3 m stride (~1.2 m/s), the sole on the ground ~60% of a stride; jogging at ~2.8 steps/s,
1.8 m stride (~2.5 m/s), the sole down ~38% of a stride (a flight phase), accelerating from a walk
over the first steps and slowing at the end. ``speed`` scales cadence (by speed^0.6, up to what
a walk or run allows) and stride (by speed^0.4, up to the longest stride the joint limits allow);
``stride_m`` sets the stride.
"""

from __future__ import annotations

import numpy as np

from poseaug_stream.data.procedural.curves import minjerk
from poseaug_stream.data.procedural.gait import (SETTLE_S, GaitBody, RoutePose, StepParams, arc_poses, gait_body,
                                                route_placements, steps_from_placements)
from poseaug_stream.data.procedural.plan import BodyPlan
from poseaug_stream.data.procedural.style import Context

WALK_CADENCE_HZ = 1.8
WALK_STRIDE_M = 1.3
WALK_DUTY = 0.32  # planted flat; with the heel and ball rolls the sole is down ~60% of a stride
WALK_ROLL = (0.28, 0.88)  # toe-off at ~60% and heel strike at 100% of the gait cycle
RUN_CADENCE_HZ = 2.8
RUN_STRIDE_M = 1.8
RUN_DUTY = 0.22  # planted flat; with the rolls the sole is down ~38% of a stride (flight between)
RUN_ROLL = (0.08, 0.93)
# Valid strides at scale 1: longer ones need more hip extension and ankle flexion than the joint
# limits allow; speed-derived defaults stay a little below the top of the range.
WALK_STRIDE_RANGE_M = (0.3, 1.6)
RUN_STRIDE_RANGE_M = (0.8, 2.0)
WALK_CADENCE_MAX_HZ = 2.6  # beyond this people run
RUN_CADENCE_MAX_HZ = 4.2
SIDE_STEP_RANGE_M = (0.1, 0.45)  # wider steps tilt the shank past what the ankle allows


def walk_params(ctx: Context, jitter: float = 0.0) -> StepParams:
    st = ctx.style
    step = 1.0 / min(WALK_CADENCE_HZ * st.cadence * ctx.speed**0.6, WALK_CADENCE_MAX_HZ) * (1.0 + jitter)
    return StepParams(step, WALK_DUTY, 0.055 * ctx.scale * st.clearance, np.radians(40.0), -np.radians(22.0),
                      peak=0.42, roll=WALK_ROLL)


def walk_stride(ctx: Context) -> float:
    if ctx.stride_m is not None:
        return ctx.stride_m
    lo, hi = WALK_STRIDE_RANGE_M
    return float(np.clip(WALK_STRIDE_M * ctx.scale * ctx.style.stride * ctx.speed**0.4, lo * ctx.scale,
                         0.9 * hi * ctx.scale))


def _wander(ctx: Context, steps: int, step_m: float) -> list[tuple[np.ndarray, float]]:
    """Body poses one step apart on a gently meandering line from the origin facing +Z, the
    first only half a step on (a short first step from standing)."""
    amp = np.radians(ctx.rng.uniform(0.0, 10.0))
    wavelength = ctx.rng.uniform(6.0, 14.0) * ctx.scale
    phase = ctx.rng.uniform(0.0, 2.0 * np.pi)
    sigma = (np.arange(steps) + 0.5) * step_m
    heading = amp * (np.sin(2 * np.pi * sigma / wavelength + phase) - np.sin(phase))
    # Integrate the path at 1/8 step resolution so curvature does not shorten the steps.
    fine = np.linspace(0.0, sigma[-1], 8 * steps + 1)
    h_fine = amp * (np.sin(2 * np.pi * fine / wavelength + phase) - np.sin(phase))
    d = np.diff(fine)[:, None] * np.stack([np.sin(h_fine[:-1]), np.cos(h_fine[:-1])], axis=1)
    pos = np.vstack([[0.0, 0.0], np.cumsum(d, axis=0)])
    return [(np.array([np.interp(sg, fine, pos[:, 0]), np.interp(sg, fine, pos[:, 1])]), float(h))
            for sg, h in zip(sigma, heading)]


def _gait_route(ctx: Context, poses, params: list[StepParams], first_side: int, width: float,
                toe_out: float) -> list[RoutePose]:
    return [RoutePose((first_side + i) % 2, xz, h, p, 0.0, width, toe_out, 0.01 * ctx.scale)
            for i, ((xz, h), p) in enumerate(zip(poses, params))]


def _finish(ctx: Context, placements, body: GaitBody, step_m: float, extras: dict | None = None) -> BodyPlan:
    steps = steps_from_placements(ctx, np.zeros(2), 0.0, 0.0, placements)
    plan = gait_body(ctx, steps, body, step_m=step_m)
    plan.extras.update(extras or {})
    if placements:
        plan.extras["footstep_positions_m"] = np.array([[p.xz[0], p.ground, p.xz[1]] for p in placements])
        plan.extras["footstep_sides"] = np.array([p.side for p in placements], dtype=np.int8)
        plan.extras["footstep_land_s"] = np.array([p.t_land for p in placements])
        plan.point_keys = frozenset({"footstep_positions_m"})
    return plan


def walk(ctx: Context) -> BodyPlan:
    """Walking forward on a gently meandering line, starting and stopping in the standing pose."""
    stride = walk_stride(ctx)
    step_m = stride / 2.0
    p0 = walk_params(ctx)
    n = int(ctx.duration_s / p0.step_s) + 2
    params = [walk_params(ctx, float(j)) for j in ctx.rng.normal(scale=0.025, size=n)]
    params[0] = StepParams(**{**vars(params[0]), "step_s": 1.2 * p0.step_s})  # gait initiation is slower
    poses = _wander(ctx, n, step_m)
    route = _gait_route(ctx, poses, params, int(ctx.rng.integers(2)), ctx.style.gait_width_m,
                        ctx.style.toe_out_rad)
    placements = route_placements(ctx, route, SETTLE_S, ctx.duration_s - SETTLE_S)
    return _finish(ctx, placements, GaitBody(), step_m, {"stride_m": np.array(stride)})


def _run_params(ctx: Context, r: float) -> StepParams:
    """Step parameters between walking (r = 0) and running (r = 1)."""
    walk_p, st = walk_params(ctx), ctx.style
    run_step = 1.0 / min(RUN_CADENCE_HZ * st.cadence * ctx.speed**0.6, RUN_CADENCE_MAX_HZ)
    lerp = lambda a, b: a + (b - a) * r  # noqa: E731
    return StepParams(lerp(walk_p.step_s, run_step), lerp(WALK_DUTY, RUN_DUTY),
                      lerp(0.055, 0.28) * ctx.scale * st.clearance, np.radians(lerp(40.0, 35.0)),
                      -np.radians(lerp(22.0, 8.0)), peak=lerp(0.42, 0.34),
                      roll=(lerp(WALK_ROLL[0], RUN_ROLL[0]), lerp(WALK_ROLL[1], RUN_ROLL[1])))


def run(ctx: Context) -> BodyPlan:
    """Running: accelerating from a walk over seven steps, steady running, slowing to a stop."""
    s = ctx.scale
    if ctx.stride_m is not None:
        stride_run = ctx.stride_m
    else:
        lo, hi = RUN_STRIDE_RANGE_M
        stride_run = float(np.clip(RUN_STRIDE_M * s * ctx.style.stride * ctx.speed**0.4, lo * s, 0.95 * hi * s))
    stride_walk = min(walk_stride(ctx), stride_run)
    ramp_steps = 7  # people take several steps to get up to (and down from) running speed
    run_step = _run_params(ctx, 1.0).step_s
    first = int(ctx.rng.integers(2))
    t_end = ctx.duration_s - SETTLE_S
    # The most steps whose speed-up and slow-down (ramps of intensity 0 -> 1 -> 0) all fit.
    placements, lengths = [], np.zeros(1)
    for n_fit in range(int(ctx.duration_s / run_step) + 2, 0, -1):
        k = np.arange(n_fit)
        intensity = np.minimum(minjerk((k + 0.5) / ramp_steps), minjerk((n_fit - k - 0.5) / ramp_steps))
        params = [_run_params(ctx, float(r)) for r in intensity]
        # Steps lengthen after the cadence picks up (and shorten before it drops) so the body keeps
        # up with the feet while it speeds up and slows down.
        lengths = stride_walk / 2.0 + (stride_run - stride_walk) / 2.0 * intensity**4
        poses = [(np.array([0.0, x]), 0.0) for x in np.cumsum(lengths)]
        route = _gait_route(ctx, poses, params, first, 0.75 * ctx.style.gait_width_m, ctx.style.toe_out_rad)
        placements = route_placements(ctx, route, SETTLE_S, t_end)
        if len(placements) == n_fit + 1:
            break
    body = GaitBody(drop_m=0.03 * s, bounce_m=0.035 * s, sway=0.25, lean_rad=np.radians(6.0), tilt_rad=np.radians(3.0),
                    arm_swing_rad=np.radians(32.0), elbow_rad=np.radians(65.0), gaze_pitch_rad=np.radians(6.0),
                    pelvis_yaw_rad=np.radians(6.0), pelvis_roll_rad=np.radians(2.5))
    return _finish(ctx, placements, body, float(np.mean(lengths)), {"stride_m": np.array(stride_run)})


def _blend(a: StepParams, b: StepParams) -> StepParams:
    """Half-way step parameters, for the step that changes from one way of stepping to another."""
    mid = lambda x, y: 0.5 * (x + y)  # noqa: E731
    return StepParams(mid(a.step_s, b.step_s), mid(a.duty, b.duty), mid(a.clearance, b.clearance),
                      mid(a.pitch_off, b.pitch_off), mid(a.pitch_land, b.pitch_land), a.lead, mid(a.peak, b.peak),
                      (mid(a.roll[0], b.roll[0]), mid(a.roll[1], b.roll[1])))


def turn(ctx: Context) -> BodyPlan:
    """Turning: turns on the spot (stepping round by up to 40 deg a step) alternating with walks
    along arcs of 1-2.5 m radius, in seeded directions."""
    st, s, rng = ctx.style, ctx.scale, ctx.rng
    step_m = 0.92 * walk_stride(ctx) / 2.0  # people take shorter steps on a curve
    walk_p = walk_params(ctx)
    pivot_p = StepParams(0.62 / np.sqrt(ctx.speed), 0.6, 0.035 * s * st.clearance, np.radians(12.0), 0.0,
                         roll=(0.1, 0.95))
    leave_p = StepParams(**{**vars(pivot_p), "duty": walk_p.duty, "roll": walk_p.roll})
    set_off = StepParams(**{**vars(walk_p), "step_s": 1.2 * walk_p.step_s})
    set_off_after_turn = StepParams(**{**vars(_blend(walk_p, pivot_p)), "step_s": 1.2 * walk_p.step_s})
    poses: list[RoutePose] = []
    centre, heading, side = np.zeros(2), 0.0, int(rng.integers(2))
    budget = ctx.duration_s
    elapsed = 0.0
    spot = bool(rng.integers(2))
    while elapsed < budget:
        if spot:
            angle = rng.choice([-1.0, 1.0]) * np.radians(rng.uniform(70.0, 180.0))
            k = int(np.ceil(abs(angle) / np.radians(40.0)))
            for j in range(1, k + 1):
                h = heading + angle * j / k
                # The first step of a turn on the spot still leaves the walk: walking timing.
                p = leave_p if j == 1 and poses else pivot_p
                poses.append(RoutePose(side, centre, h, p, width_m=st.gait_width_m))
                side = 1 - side
            heading += angle
            elapsed += k * pivot_p.step_s
        else:
            # A short first step: the walk starts from standing (or from a turn on the spot).
            arc = arc_poses(centre, heading, step_m, rng.uniform(1.0, 2.5) * s,
                            rng.choice([-1.0, 1.0]) * np.radians(rng.uniform(60.0, 180.0)), first=0.5)
            arc += arc_poses(arc[-1][0], arc[-1][1], step_m, np.inf, 0.0, rng.integers(1, 4) * step_m)
            for i, (xz, h) in enumerate(arc):
                # Setting off (from standing or a turn on the spot) is slower, as it is for people.
                p = (set_off_after_turn if poses else set_off) if i == 0 else walk_p
                poses.append(RoutePose(side, xz, h, p, width_m=st.gait_width_m, toe_out=st.toe_out_rad,
                                       jitter_m=0.01 * s))
                side = 1 - side
            centre, heading = arc[-1][0], arc[-1][1]
            elapsed += len(arc) * walk_p.step_s
        spot = not spot
    placements = route_placements(ctx, poses, SETTLE_S, ctx.duration_s - SETTLE_S)
    return _finish(ctx, placements, GaitBody(), step_m)


def side_step(ctx: Context) -> BodyPlan:
    """Side-stepping: step-close to one side two to four times, pause, and back the other way."""
    st, s, rng = ctx.style, ctx.scale, ctx.rng
    if ctx.stride_m is not None:
        reach = ctx.stride_m
    else:
        reach = float(np.clip(0.38 * s * ctx.speed**0.3, SIDE_STEP_RANGE_M[0] * s, SIDE_STEP_RANGE_M[1] * s))
    p = StepParams(0.5 / (st.cadence * np.sqrt(ctx.speed)), 0.66, 0.035 * s * st.clearance, np.radians(8.0), 0.0)
    poses: list[RoutePose] = []
    centre = np.zeros(2)
    direction = 1.0 if rng.integers(2) else -1.0
    elapsed = 0.0
    while elapsed < ctx.duration_s:
        lead = 0 if direction > 0 else 1
        for k in range(int(rng.integers(2, 5))):
            centre = centre + np.array([direction * reach, 0.0])
            pause = k == 0 and bool(poses)
            first = StepParams(**{**vars(p), "step_s": p.step_s + (rng.uniform(0.3, 0.6) if pause else 0.0)})
            poses.append(RoutePose(lead, centre, 0.0, first, width_m=st.gait_width_m))
            poses.append(RoutePose(1 - lead, centre, 0.0, p, width_m=st.gait_width_m))
            elapsed += 2 * p.step_s + (0.45 if pause else 0.0)
        direction = -direction
    placements = route_placements(ctx, poses, SETTLE_S, ctx.duration_s - SETTLE_S, parity=1)
    body = GaitBody(drop_m=0.02 * s, sway=0.5, arm_swing_rad=0.0, elbow_rad=np.radians(4.0),
                    gaze_pitch_rad=0.0, pelvis_yaw_rad=0.0)
    return _finish(ctx, placements, body, reach, {"side_step_m": np.array(reach)})
