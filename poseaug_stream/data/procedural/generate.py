"""``generate_motion``: the table of generated kinds, input checks, and assembly of the result.

Each kind is a function ``Context -> BodyPlan`` designed in a local frame (standing at the
origin, facing +Z, on the floor y = 0); this module turns the plan to the performer's heading,
solves it into joint rotations and wraps it as a :class:`MotionSequence` with the feet's contact
flags, the ground under each foot and the kind's own arrays in ``extras``.
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

from poseaug_stream.body.skeleton import load_skeleton
from poseaug_stream.data.procedural import in_place, locomotion, mixed, sit, stairs
from poseaug_stream.data.procedural.feet import FootGeometry
from poseaug_stream.data.procedural.plan import BodyPlan, transformed
from poseaug_stream.data.procedural.solve import solve_plan
from poseaug_stream.data.procedural.style import Context, draw_style, kind_rng
from poseaug_stream.data.motion import MotionSequence
from poseaug_stream.errors import InputError

KindBuilder = Callable[[Context], BodyPlan]

_BUILDERS: dict[str, KindBuilder] = {
    "walk": locomotion.walk,
    "run": locomotion.run,
    "turn": locomotion.turn,
    "side_step": locomotion.side_step,
    "squat": in_place.squat,
    "jumping_jacks": in_place.jumping_jacks,
    "arm_raise": in_place.arm_raise,
    "wave": in_place.wave,
    "stairs_up": stairs.stairs_up,
    "stairs_down": stairs.stairs_down,
    "sit_stand": sit.sit_stand,
    "stand": in_place.stand,
    "tpose": in_place.tpose,
    "mixed": mixed.mixed,
}
GENERATED_KINDS: tuple[str, ...] = tuple(_BUILDERS)

# stride_m means a stride (two steps) for these kinds; see each kind for its range at scale 1.
_STRIDE_RANGES_M = {
    "walk": locomotion.WALK_STRIDE_RANGE_M,
    "turn": locomotion.WALK_STRIDE_RANGE_M,
    "mixed": locomotion.WALK_STRIDE_RANGE_M,
    "run": locomotion.RUN_STRIDE_RANGE_M,
    "side_step": locomotion.SIDE_STEP_RANGE_M,
    "stairs_up": stairs.STRIDE_RANGE_M,
    "stairs_down": stairs.STRIDE_RANGE_M,
}
SECONDS_RANGE = (0.5, 600.0)  # an hour at 60 Hz would be ~370 MB of rotations; generate several clips
SPEED_RANGE = (0.25, 3.0)
FPS_RANGE = (10.0, 1000.0)
HEIGHT_RANGE_M = (0.5, 2.5)


def normalise_kind(kind: str) -> str:
    """The canonical name of a kind ('side-step' -> 'side_step'); InputError for unknown kinds."""
    name = str(kind).strip().lower().replace("-", "_")
    if name not in _BUILDERS:
        raise InputError(None, "kind", f"unknown motion kind {kind!r}; known kinds: {', '.join(GENERATED_KINDS)}")
    return name


def _number(field: str, value, lo: float, hi: float, unit: str) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InputError(None, field, f"must be a number, got {value!r}") from None
    if not (math.isfinite(x) and lo <= x <= hi):
        raise InputError(None, field, f"must be within {lo:g}..{hi:g} {unit}, got {value!r}")
    return x


def generate_motion(kind: str, seconds: float = 10.0, seed: int = 0, speed: float = 1.0,
                    stride_m: float | None = None, height_m: float | None = None,
                    fps: float = 60.0) -> MotionSequence:
    """A procedural SMPL-24 motion of ``kind`` (see ``GENERATED_KINDS``), ``seconds`` long at ``fps``.

    ``seed`` picks the performer's style and the kind's choices (same seed, same output);
    ``speed`` is a tempo multiplier (1 = typical adult), ``stride_m`` a stride (two steps, m) for
    stepping kinds, ``height_m`` the body's stature (default the SMPL mean, 1.70 m). The result
    faces a seeded heading (the T-pose always faces +Z) on the floor y = 0 and has in ``extras``:
    ``foot_contact`` (T, 2) bool [left, right], the foot planted flat (ankle and toe joints still);
    ``ground_contact`` (T, 2) bool, the sole on the ground (also while rolling on heel or ball);
    ``ground_height_m`` (T, 2), the surface under each ankle; and kind-specific arrays (step
    heights of stairs, footsteps, the chair, mixed segments). Raises InputError on bad input.
    """
    name = normalise_kind(kind)
    seconds = _number("seconds", seconds, *SECONDS_RANGE, "s")
    speed = _number("speed", speed, *SPEED_RANGE, "(tempo multiplier)")
    fps = _number("fps", fps, *FPS_RANGE, "Hz")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(None, "seed", f"must be a non-negative integer, got {seed!r}")
    if height_m is not None:
        height_m = _number("height_m", height_m, *HEIGHT_RANGE_M, "m")
    skeleton = load_skeleton("neutral", height_m)
    if stride_m is not None:
        if name not in _STRIDE_RANGES_M:
            raise InputError(None, "stride_m", f"applies to {', '.join(_STRIDE_RANGES_M)} only, not {name!r}")
        lo, hi = (v * skeleton.scale for v in _STRIDE_RANGES_M[name])
        stride_m = _number("stride_m", stride_m, lo, hi, f"m for {name} on a {skeleton.stature_m:.2f} m body")

    frames = max(int(round(seconds * fps)), 2)
    t = np.arange(frames) / fps
    style = draw_style(int(seed), skeleton.scale)
    ctx = Context(t, fps, skeleton, FootGeometry.from_skeleton(skeleton), style, kind_rng(int(seed), name),
                  speed, stride_m)
    plan = _BUILDERS[name](ctx)
    # The calibration pose keeps the canonical heading; everything else faces the performer's way.
    heading = 0.0 if name == "tpose" else style.heading_rad
    plan = transformed(plan, heading, np.zeros(3))
    solved = solve_plan(plan, skeleton, t, fps, kind_rng(int(seed), "noise"), style.noise)
    extras = {"foot_contact": plan.feet.contact.copy(), "ground_contact": plan.feet.grounded.copy(),
              "ground_height_m": plan.ground_m.copy(), **plan.extras}
    return MotionSequence(
        rotations=solved.rotations, trans_m=solved.trans_m, fps=fps, gender="neutral",
        rest_joints_m=None if height_m is None else skeleton.rest_joints_m.copy(),
        name=f"{name}_s{seed}", source=f"generated:{name}", extras=extras)
