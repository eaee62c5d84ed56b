"""``mixed``: a seeded random sequence of the other kinds, chained where the last one stopped.

Every kind begins and ends standing still in the canonical stance, so a segment is turned and
moved to start where (and facing the way) the previous one ended, and the seams are continuous;
the solver then adds noise and smooths the pelvis over the whole clip. After a staircase the
person carries on on the landing. The same seed keeps the same person (style) throughout.
Extras: ``segment_kinds`` (S,) names, ``segment_start_frame`` (S,) and ``segment_kind_index``
(T,) int8 indices into ``GENERATED_KINDS``.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from poseaug_stream.data.procedural import in_place, locomotion, sit, stairs
from poseaug_stream.data.procedural.plan import BodyPlan, concatenate, stance_frame, transformed
from poseaug_stream.data.procedural.style import Context

# kind -> (builder, relative weight, shortest and longest segment in seconds)
SEGMENTS = {
    "walk": (locomotion.walk, 3.0, 4.0, 8.0),
    "turn": (locomotion.turn, 2.0, 5.0, 9.0),
    "run": (locomotion.run, 1.5, 5.0, 8.0),
    "side_step": (locomotion.side_step, 1.0, 4.0, 7.0),
    "stairs_up": (stairs.stairs_up, 1.0, 5.0, 8.0),
    "stairs_down": (stairs.stairs_down, 1.0, 5.0, 8.0),
    "squat": (in_place.squat, 1.0, 5.0, 8.0),
    "jumping_jacks": (in_place.jumping_jacks, 1.0, 4.0, 7.0),
    "arm_raise": (in_place.arm_raise, 1.0, 4.0, 7.0),
    "wave": (in_place.wave, 1.0, 4.0, 6.0),
    "sit_stand": (sit.sit_stand, 1.0, 7.0, 10.0),
    "stand": (in_place.stand, 1.5, 2.0, 5.0),
}
_STRIDE_KINDS = ("walk", "turn")  # a requested stride applies to walking segments


def plan_segments(rng: np.random.Generator, seconds: float) -> list[tuple[str, float]]:
    """(kind, seconds) pairs that add up to ``seconds``, no kind twice in a row."""
    names = list(SEGMENTS)
    weights = np.array([SEGMENTS[k][1] for k in names])
    out: list[tuple[str, float]] = []
    left = seconds
    while left > 0:
        options = [i for i, k in enumerate(names) if not out or k != out[-1][0]]
        w = weights[options] / weights[options].sum()
        kind = names[options[int(rng.choice(len(options), p=w))]]
        lo, hi = SEGMENTS[kind][2:]
        d = float(rng.uniform(lo, hi))
        if left - d < 2.5:  # too little would be left for another segment: this one is the last
            d = left
            if d < lo:  # and too short for the kind drawn
                kind = "stand"
        out.append((kind, d))
        left -= d
    return out


def mixed(ctx: Context) -> BodyPlan:
    """The concatenated plan (see the module docstring)."""
    from poseaug_stream.data.procedural.generate import GENERATED_KINDS

    segments = plan_segments(ctx.rng, ctx.duration_s)
    bounds = np.round(np.cumsum([0.0] + [d for _, d in segments]) * ctx.fps).astype(int)
    bounds[-1] = ctx.num_frames
    plans: list[BodyPlan] = []
    labels = []
    for (kind, _), a, b in zip(segments, bounds[:-1], bounds[1:]):
        if b - a < 2:
            continue
        seg_ctx = replace(ctx, t=np.arange(b - a) / ctx.fps,
                          rng=np.random.default_rng(ctx.rng.integers(2**63)),
                          stride_m=ctx.stride_m if kind in _STRIDE_KINDS else None)
        plan = SEGMENTS[kind][0](seg_ctx)
        if plans:
            end, end_heading = stance_frame(plans[-1], plans[-1].num_frames - 1)
            start, start_heading = stance_frame(plan, 0)
            yaw = end_heading - start_heading
            c, s = np.cos(yaw), np.sin(yaw)
            turned = np.array([c * start[0] + s * start[2], start[1], -s * start[0] + c * start[2]])
            plan = transformed(plan, yaw, end - turned)
        plans.append(plan)
        labels.append((kind, a, b))
    kind_index = np.concatenate([np.full(b - a, GENERATED_KINDS.index(k), dtype=np.int8) for k, a, b in labels])
    out = concatenate(plans)
    out.extras = {"segment_kinds": np.array([k for k, _, _ in labels]),
                  "segment_start_frame": np.array([a for _, a, _ in labels]),
                  "segment_kind_index": kind_index}
    return out
