"""Stepping: footstep timing, routes for the body, and the body that goes with stepping feet.

Locomotion kinds describe a route as :class:`RoutePose` s (centre on the ground, heading, the
foot that steps there and :class:`StepParams`); :func:`route_placements` keeps as much of it as
fits, ends it in the canonical stance, places the feet at the gait width and times the steps
with :func:`gait_times` (a step period and a duty factor: the share of the time between two
landings of a foot that it stays planted flat; its rolls on ball and heel add ground contact).
:func:`steps_from_placements` adds the standing start and :func:`gait_body` designs pelvis,
trunk, arms and gaze around the feet. Every route starts and ends in the canonical stance, so
kinds chain without a seam.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from poseaug_stream.data.procedural.curves import gaussian_smooth, window
from poseaug_stream.data.procedural.feet import FeetTrack, Step, Terrain, build_feet_track, flat_terrain
from poseaug_stream.data.procedural.pelvis import (forward_offsets, heading_from_feet, left_of, pelvis_height,
                                                  pelvis_rotation, pelvis_xz_from_steps, stepping_activity)
from poseaug_stream.data.procedural.plan import BodyPlan
from poseaug_stream.data.procedural.style import Context
from poseaug_stream.data.procedural.upper import ArmPose, upper_body

SETTLE_S = 0.6  # standing still at both ends of a stepping kind (lets the pelvis settle)


@dataclass
class Placement:
    """A foot placement in a route (see :class:`~poseaug_stream.data.procedural.feet.Step`);
    ``swing_s`` is the duration of the swing that ends here."""

    side: int
    xz: np.ndarray
    yaw: float
    ground: float
    t_land: float
    swing_s: float
    clearance: float
    pitch_off: float = 0.0
    pitch_land: float = 0.0
    lead: str = "even"
    peak: float = 0.5
    roll: tuple[float, float] = (0.15, 0.9)


def place(ctx: Context, side: int, centre_xz: np.ndarray, heading: float, width_m: float, toe_out: float,
          jitter_m: float = 0.0) -> tuple[np.ndarray, float]:
    """Ankle ground position (2,) and yaw of one foot beside a body pose."""
    sign = 1.0 if side == 0 else -1.0
    xz = np.asarray(centre_xz, float) + sign * 0.5 * width_m * left_of(np.array([heading]))[0]
    if jitter_m:
        xz = xz + ctx.rng.normal(scale=jitter_m, size=2)
        toe_out = toe_out + ctx.rng.normal(scale=np.radians(1.5))
    return xz, heading + sign * toe_out


def canonical(ctx: Context, side: int, centre_xz: np.ndarray, heading: float) -> tuple[np.ndarray, float]:
    """Ankle ground position (2,) and yaw of one foot in the canonical (rest-pose) stance."""
    return ctx.foot.stance_xz(centre_xz, heading, side), heading


def gait_times(t_start: float, step_s: np.ndarray, duty: np.ndarray,
               sides: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Landing times and swing durations (both (K,)) of K steps of feet ``sides`` (K,), the first
    foot lifting at ``t_start``; ``step_s`` (K,) is the time from the previous landing and ``duty``
    (K,) the fraction of the time between two landings of the same foot that it stays planted."""
    land = np.empty(len(step_s))
    swing = np.empty(len(step_s))
    prev: dict[int, float] = {}
    for i, (step, d, side) in enumerate(zip(step_s, duty, sides)):
        if i == 0:
            swing[0] = (1.0 - d) * 2.0 * step
            land[0] = t_start + swing[0]
        else:
            land[i] = land[i - 1] + step
            swing[i] = (1.0 - d) * (land[i] - prev.get(int(side), land[i] - 2.0 * step))
        prev[int(side)] = land[i]
    return land, swing


@dataclass(frozen=True)
class StepParams:
    """Timing and swing shape of one step: ``step_s`` after the previous landing, duty factor
    (the planted-flat share of the time between two landings of the foot), sole clearance (m),
    push-off and pre-landing pitch (rad), lead profile, clearance peak and roll fractions
    (see :class:`~poseaug_stream.data.procedural.feet.Step`)."""

    step_s: float
    duty: float
    clearance: float
    pitch_off: float = 0.0
    pitch_land: float = 0.0
    lead: str = "even"
    peak: float = 0.5
    roll: tuple[float, float] = (0.15, 0.9)


@dataclass(frozen=True)
class RoutePose:
    """A body pose on a route with the foot that steps there and how."""

    side: int
    xz: np.ndarray
    heading: float
    params: StepParams
    ground: float = 0.0
    width_m: float = 0.16
    toe_out: float = 0.0
    jitter_m: float = 0.0


def route_placements(ctx: Context, route: list[RoutePose], t_start: float, t_end: float,
                     parity: int | None = None, short_stop: bool = True) -> list[Placement]:
    """Placements for the longest prefix of ``route`` that ends, standing canonically, by ``t_end``.

    The last kept pose is stepped onto in the canonical stance and the other foot closes beside it
    (a slightly slower step); with ``short_stop`` the last step only goes half way, as people
    stop. ``parity`` (0/1) keeps only prefixes of even/odd length. Returns [] when not even one
    step fits.
    """
    for k in range(len(route), 0, -1):
        if parity is not None and k % 2 != parity:
            continue
        poses = list(route[:k])
        if k >= 2 and short_stop:
            # Stopping takes a short last step: half way between the last two poses.
            a, b = poses[-2], poses[-1]
            poses[-1] = RoutePose(b.side, 0.5 * (a.xz + b.xz), b.heading, b.params, b.ground, b.width_m, b.toe_out)
        last = poses[-1]
        close = RoutePose(1 - last.side, last.xz, last.heading,
                          StepParams(**{**vars(last.params), "step_s": 1.15 * last.params.step_s}), last.ground)
        poses.append(close)
        sides = np.array([p.side for p in poses])
        land, swing = gait_times(t_start, np.array([p.params.step_s for p in poses]),
                                 np.array([p.params.duty for p in poses]), sides)
        if land[-1] > t_end:
            continue
        out = []
        for i, (p, tl, sw) in enumerate(zip(poses, land, swing)):
            if i >= k - 1:
                xz, yaw = canonical(ctx, p.side, p.xz, p.heading)
            else:
                xz, yaw = place(ctx, p.side, p.xz, p.heading, p.width_m, p.toe_out, p.jitter_m)
            q = p.params
            out.append(Placement(p.side, xz, yaw, p.ground, float(tl), float(sw), q.clearance, q.pitch_off,
                                 q.pitch_land, q.lead, q.peak, q.roll))
        return out
    return []


def steps_from_placements(ctx: Context, start_xz: np.ndarray, start_heading: float, start_ground: float,
                          placements: list[Placement]) -> list[Step]:
    """Footsteps: both feet standing canonically at the start, then ``placements`` in time order."""
    steps = []
    for side in (0, 1):
        xz, yaw = canonical(ctx, side, start_xz, start_heading)
        steps.append(Step(side, xz, yaw, start_ground, -np.inf, np.inf))
    for p in placements:
        steps.append(Step(p.side, np.asarray(p.xz, float), p.yaw, p.ground, p.t_land, np.inf, p.clearance,
                          p.pitch_off, p.pitch_land, p.lead, p.peak, p.roll))
    # A foot lifts when the swing to its next placement starts.
    last: dict[int, Step] = {0: steps[0], 1: steps[1]}
    for p, st in zip(placements, steps[2:]):
        prev = last[p.side]
        prev.t_lift = p.t_land - p.swing_s
        if prev.t_lift < prev.t_land:
            raise ValueError(f"step timing: a foot lifts at {prev.t_lift:.3f} s, before it lands "
                             f"at {prev.t_land:.3f} s")
        last[p.side] = st
    return steps


def arc_poses(centre_xz: np.ndarray, heading: float, step_m: float, radius_m: float, angle_rad: float,
              length_m: float | None = None, first: float = 1.0) -> list[tuple[np.ndarray, float]]:
    """Body poses one step apart along a straight line (``radius_m`` = inf, ``length_m`` long) or
    an arc turning by ``angle_rad`` (> 0 to the left); the first pose is ``first`` of a step on
    (0.5 for a short first step from standing), the last one at the end of the line or arc."""
    length = length_m if np.isinf(radius_m) else radius_m * abs(angle_rad)
    n = max(1, int(round(length / step_m - first + 1.0)))
    d = length / max(n - 1 + first, 1e-9)
    along = (np.arange(n) + first) * d  # arc length of each pose
    if np.isinf(radius_m):
        fwd = np.array([np.sin(heading), np.cos(heading)])
        return [(np.asarray(centre_xz, float) + fwd * a, heading) for a in along]
    sign = np.sign(angle_rad)
    # The centre of the arc is to the left for a left turn.
    pivot = np.asarray(centre_xz, float) + sign * radius_m * left_of(np.array([heading]))[0]
    poses = []
    for a in along:
        h = heading + sign * a / radius_m
        poses.append((pivot - sign * radius_m * left_of(np.array([h]))[0], h))
    return poses


def stance_bumps(contact: np.ndarray, fps: float, max_s: float) -> np.ndarray:
    """(T,) a C2 bump over every stance interval of a foot (T,) shorter than ``max_s`` (landings
    of a gait, not quiet standing), peaking at mid-stance."""
    c = np.concatenate([[False], contact, [False]]).astype(np.int8)
    starts = np.flatnonzero(np.diff(c) == 1)
    stops = np.flatnonzero(np.diff(c) == -1)
    out = np.zeros(contact.size)
    frames = np.arange(contact.size)
    for a, b in zip(starts, stops):
        if a == 0 or b == contact.size or (b - a) / fps > max_s:
            continue
        out += window(frames, a - 0.5, b - 0.5)
    return out


@dataclass(frozen=True)
class GaitBody:
    """How the body moves over stepping feet (angles in radians, lengths in metres).

    Attributes:
        drop_m: pelvis lowering while stepping (knees soft); bounce_m: extra lowering at mid-stance.
        sway: fraction of the weight shift the pelvis makes sideways.
        lean_rad: extra forward trunk lean while stepping; tilt_rad: pelvis anterior tilt.
        arm_swing_rad: amplitude of the arm swing; elbow_rad: extra elbow flexion while stepping.
        gaze_pitch_rad: extra downward gaze while stepping; pelvis_yaw_rad, pelvis_roll_rad:
        amplitude of the pelvis rotation and obliquity of the gait. lead_m: how far ahead of the
        planted foot the pelvis is at mid-stance (the front foot then lands nearer the body).
    """

    drop_m: float = 0.012
    bounce_m: float = 0.0
    sway: float = 0.35
    lean_rad: float = 0.0
    tilt_rad: float = 0.0
    arm_swing_rad: float = np.radians(18.0)
    elbow_rad: float = np.radians(6.0)
    gaze_pitch_rad: float = np.radians(5.0)
    pelvis_yaw_rad: float = np.radians(5.0)
    pelvis_roll_rad: float = np.radians(3.0)
    lead_m: float = 0.025


def gait_body(ctx: Context, steps: list[Step], body: GaitBody, terrain: Terrain = flat_terrain,
              step_m: float = 0.6) -> BodyPlan:
    """The whole-body plan over footsteps: pelvis following the feet, counter-rotating trunk,
    arms swinging against the legs (``step_m`` is the step length their swing is scaled to),
    head stabilised and looking into turns; ``terrain`` gives the ground under the feet."""
    t, fps, st = ctx.t, ctx.fps, ctx.style
    feet: FeetTrack = build_feet_track(steps, t, ctx.foot)
    heading = heading_from_feet(feet, fps)
    act = stepping_activity(feet, fps)
    xz = pelvis_xz_from_steps(steps, t, ctx.foot, fps, sway=body.sway * st.sway, lead_m=body.lead_m)
    # Only short (running) stances give: walking steps in the same clip keep their height.
    bumps = sum(stance_bumps(feet.contact[:, s], fps, 0.28) for s in (0, 1))
    y = pelvis_height(feet, ctx.foot, fps, drop_m=body.drop_m * act) - body.bounce_m * bumps

    # Arms swing against the legs: the left arm forward when the right foot is ahead. A short
    # delay makes the arms trail the legs as they do.
    ahead = forward_offsets(feet, xz, heading)
    diff = ahead[:, 1] - ahead[:, 0]
    diff = np.interp(t - 0.06, t, diff)
    swing = np.tanh(diff / max(step_m, 1e-3) * 1.2)
    # The pelvis turns with the forward leg and drops on the side of the swinging leg.
    yaw = body.pelvis_yaw_rad * swing
    lift = feet.lift_m[:, 0] - feet.lift_m[:, 1]
    roll = -body.pelvis_roll_rad * np.tanh(lift / (0.04 * ctx.scale))
    pelvis_rot = pelvis_rotation(heading, yaw=yaw, tilt=body.tilt_rad * act, roll=roll)

    n = ctx.num_frames
    amp = body.arm_swing_rad * st.arm_swing
    base = ArmPose.relaxed(n, st.arm_hang_rad, st.elbow_rad)
    # The elbow bends a little more as the arm swings forward.
    left = base.plus(flex=amp * swing + 0.1 * amp * act,
                     elbow=body.elbow_rad * act + 0.3 * amp * np.maximum(swing, 0))
    right = base.plus(flex=-amp * swing + 0.1 * amp * act,
                      elbow=body.elbow_rad * act + 0.3 * amp * np.maximum(-swing, 0))
    # The chest counter-rotates against the pelvis and stays upright over its obliquity.
    upper = upper_body(n, left, right, spine_flex=st.posture_rad + (st.trunk_lean_rad + body.lean_rad) * act,
                       spine_lateral=0.8 * roll, spine_twist=-1.3 * yaw)

    # The head looks into turns a little ahead of the body.
    turn_rate = np.gradient(heading, t) if n > 1 else np.zeros(n)
    look = np.clip(gaussian_smooth(turn_rate, 0.15, fps) * 0.4, -np.radians(35), np.radians(35)) * act
    gaze_yaw = heading + look
    gaze_pitch = st.head_pitch_rad + body.gaze_pitch_rad * act
    ground = terrain(feet.ankle_m[:, :, [0, 2]])
    pelvis = np.stack([xz[:, 0], y, xz[:, 1]], axis=1)
    return BodyPlan(pelvis, pelvis_rot, feet, upper, gaze_yaw, np.broadcast_to(gaze_pitch, (n,)).copy(), ground)
