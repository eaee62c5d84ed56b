"""Climbing and descending a straight staircase, one tread per step (step-over-step).

The staircase runs along +Z from an edge ``z0`` in front of the start: level 0 before the edge,
then ``n - 1`` treads of depth ``run`` and a landing, each ``rise`` above (up) or below (down)
the last. Feet land centred on the treads; a swing up rises before it moves forward, a swing
down moves forward before it sinks and lands toes-first. The geometry goes into ``extras``:
``step_heights_m`` (n + 1,) the levels walked on, ``step_rise_m``, ``step_run_m``,
``stairs_origin_m`` (a point on the first edge at level 0) and ``stairs_direction``.
"""

from __future__ import annotations

import numpy as np

from poseaug_stream.data.procedural.feet import HEEL_BEHIND_ANKLE_M, TOE_TIP_BEYOND_TOE_JOINT_M
from poseaug_stream.data.procedural.gait import (SETTLE_S, GaitBody, RoutePose, StepParams, gait_body,
                                                route_placements, steps_from_placements)
from poseaug_stream.data.procedural.plan import BodyPlan
from poseaug_stream.data.procedural.style import Context

RISE_RANGE_M = (0.15, 0.18)  # drawn per seed; building codes allow ~0.15-0.19 m
RUN_RANGE_M = (0.27, 0.31)
STRIDE_RANGE_M = (0.44, 0.80)  # stride_m = two treads, i.e. tread run 0.22-0.40 m at scale 1
UP_CADENCE_HZ = 1.55
DOWN_CADENCE_HZ = 1.75


class Staircase:
    """A straight staircase along +Z: ``levels`` (n + 1,) heights, treads ``run_m`` deep from ``z0_m``."""

    def __init__(self, levels: np.ndarray, run_m: float, z0_m: float):
        self.levels = np.asarray(levels, dtype=np.float64)
        self.run_m = float(run_m)
        self.z0_m = float(z0_m)

    @property
    def n(self) -> int:
        return self.levels.size - 1

    def level_index(self, z: np.ndarray) -> np.ndarray:
        return np.clip(np.floor((np.asarray(z) - self.z0_m) / self.run_m).astype(int) + 1, 0, self.n)

    def height(self, xz: np.ndarray) -> np.ndarray:
        """Surface height (...,) under horizontal positions (..., 2)."""
        return self.levels[self.level_index(np.asarray(xz)[..., 1])]


def _stairs(ctx: Context, up: bool) -> BodyPlan:
    st, s, rng = ctx.style, ctx.scale, ctx.rng
    rise = float(rng.uniform(*RISE_RANGE_M)) * s
    run = ctx.stride_m / 2.0 if ctx.stride_m is not None else float(rng.uniform(*RUN_RANGE_M)) * s
    tip = (TOE_TIP_BEYOND_TOE_JOINT_M + 0.12) * s  # ankle to toe tip, roughly
    heel = HEEL_BEHIND_ANKLE_M * s
    centre_off = 0.5 * (tip - heel)  # foot centre ahead of the ankle
    z0 = tip + (0.06 if up else 0.02) * s  # the first edge just in front of the toes
    cadence = (UP_CADENCE_HZ if up else DOWN_CADENCE_HZ) * st.cadence * np.sqrt(ctx.speed)
    step_s = 1.0 / cadence
    if up:
        p = StepParams(step_s, 0.34, 0.05 * s * st.clearance, np.radians(15.0), -np.radians(4.0), "lift", 0.45,
                       roll=(0.2, 0.92))
    else:
        p = StepParams(step_s, 0.28, 0.03 * s * st.clearance, np.radians(35.0), np.radians(14.0), "reach", 0.4,
                       roll=(0.12, 0.85))
    # As many risers as fit: n placements (the last onto the landing) plus the closing step.
    n = max(int((ctx.duration_s - 2 * SETTLE_S) / step_s) - 1, 1)
    width = 0.9 * st.gait_width_m
    first = int(rng.integers(2))
    for n_try in range(n, 0, -1):
        levels = rise * np.arange(n_try + 1) if up else rise * (n_try - np.arange(n_try + 1))
        stairs = Staircase(levels, run, z0)
        route = []
        for i in range(1, n_try + 1):
            # Centre the foot on tread i; the landing (i = n) a little further in.
            z = z0 + (i - 0.5) * run - centre_off if i < n_try else z0 + (n_try - 1) * run + heel + 0.08 * s
            route.append(RoutePose((first + i - 1) % 2, np.array([0.0, z]), 0.0, p, float(levels[i]), width,
                                   0.5 * st.toe_out_rad, 0.005 * s))
        placements = route_placements(ctx, route, SETTLE_S, ctx.duration_s - SETTLE_S, short_stop=False)
        if len(placements) == n_try + 1:
            break
    steps = steps_from_placements(ctx, np.zeros(2), 0.0, float(levels[0]), placements)
    body = GaitBody(drop_m=0.03 * s, sway=0.4, lean_rad=np.radians(7.0 if up else 2.0), tilt_rad=np.radians(5.0),
                    arm_swing_rad=np.radians(10.0), elbow_rad=np.radians(8.0),
                    gaze_pitch_rad=np.radians(14.0 if up else 22.0), pelvis_yaw_rad=np.radians(3.0))
    plan = gait_body(ctx, steps, body, terrain=stairs.height, step_m=run)
    plan.extras.update({
        "step_heights_m": stairs.levels, "step_rise_m": np.array(rise), "step_run_m": np.array(run),
        "stairs_origin_m": np.array([0.0, float(levels[0]), z0]), "stairs_direction": np.array([0.0, 0.0, 1.0]),
    })
    plan.point_keys = frozenset({"stairs_origin_m"})
    plan.vector_keys = frozenset({"stairs_direction"})
    return plan


def stairs_up(ctx: Context) -> BodyPlan:
    """Climbing a straight staircase from the floor to a landing."""
    return _stairs(ctx, up=True)


def stairs_down(ctx: Context) -> BodyPlan:
    """Descending a straight staircase from a landing to the floor (y = 0)."""
    return _stairs(ctx, up=False)
