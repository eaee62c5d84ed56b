"""``BodyPlan``: what a kind designs, before the solver turns it into joint rotations.

A plan fixes the feet (planted steps and swings), the nominal pelvis position and rotation, the
upper body's local rotations and where the head looks. The solver lowers the pelvis where the
legs cannot reach, solves the legs by IK and aims neck and head. Plans can be moved (a yaw about
+Y and a translation) and chained, which is how ``mixed`` is put together.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from poseaug_stream.body.ik import axis_rotation
from poseaug_stream.data.procedural.feet import FeetTrack

_Y = np.array([0.0, 1.0, 0.0])


@dataclass
class BodyPlan:
    """A designed motion of T frames. World frame: Y up, metres, radians.

    Attributes:
        pelvis_m: (T, 3) nominal pelvis joint position (the solver may only lower it).
        pelvis_rot: (T, 3, 3) pelvis (root) rotation.
        feet: both feet's trajectories and contacts.
        upper: (T, 24, 3, 3) local rotations of spine, collars and arms (legs, neck, head unused).
        gaze_yaw, gaze_pitch: (T,) head heading and pitch (> 0 looks down) in the world.
        ground_m: (T, 2) height of the surface under each ankle.
        knee_out_rad: (T,) how far the knees point outward of the feet's heading.
        noise: gain on the solver's per-joint noise (0 for a static pose).
        extras: kind-specific arrays for ``MotionSequence.extras``.
        point_keys, vector_keys: extras holding positions / directions (last axis 3), moved with the plan.
    """

    pelvis_m: np.ndarray
    pelvis_rot: np.ndarray
    feet: FeetTrack
    upper: np.ndarray
    gaze_yaw: np.ndarray
    gaze_pitch: np.ndarray
    ground_m: np.ndarray
    knee_out_rad: np.ndarray | None = None
    noise: float = 1.0
    extras: dict[str, np.ndarray] = field(default_factory=dict)
    point_keys: frozenset[str] = frozenset()
    vector_keys: frozenset[str] = frozenset()

    @property
    def num_frames(self) -> int:
        return int(self.pelvis_m.shape[0])

    def knee_out(self) -> np.ndarray:
        return np.zeros(self.num_frames) if self.knee_out_rad is None else self.knee_out_rad


def stance_frame(plan: BodyPlan, frame: int) -> tuple[np.ndarray, float]:
    """Where the person stands at ``frame``: the ground point under the ankles' midpoint (3,)
    and the feet's mean heading (rad)."""
    f = plan.feet
    centre = np.array([f.ankle_m[frame, :, 0].mean(), f.level_m[frame].mean(), f.ankle_m[frame, :, 2].mean()])
    heading = float(np.arctan2(np.sin(f.yaw[frame]).sum(), np.cos(f.yaw[frame]).sum()))
    return centre, heading


def transformed(plan: BodyPlan, yaw: float, offset_m: np.ndarray) -> BodyPlan:
    """The plan turned by ``yaw`` about +Y through the origin, then moved by ``offset_m`` (3,)."""
    r = axis_rotation(_Y, yaw)
    off = np.asarray(offset_m, dtype=np.float64)

    def point(p: np.ndarray) -> np.ndarray:
        return p @ r.T + off

    f = plan.feet
    feet = replace(f, ankle_m=point(f.ankle_m), rot=r @ f.rot, yaw=f.yaw + yaw,
                   level_m=f.level_m + off[1])
    extras = dict(plan.extras)
    for k in plan.point_keys:
        extras[k] = point(extras[k])
    for k in plan.vector_keys:
        extras[k] = extras[k] @ r.T
    return replace(plan, pelvis_m=point(plan.pelvis_m), pelvis_rot=r @ plan.pelvis_rot, feet=feet,
                   gaze_yaw=plan.gaze_yaw + yaw, ground_m=plan.ground_m + off[1], extras=extras)


def concatenate(plans: list[BodyPlan], frame_extras: dict[str, list[np.ndarray]] | None = None) -> BodyPlan:
    """Plans one after another in time (each already placed where the previous one ends).

    Kind-specific extras are dropped (they describe one segment); ``frame_extras`` gives
    per-frame arrays, one per plan, to concatenate instead.
    """
    def cat(get):
        return np.concatenate([get(p) for p in plans], axis=0)

    fs = [p.feet for p in plans]
    feet = FeetTrack(**{k: np.concatenate([getattr(f, k) for f in fs], axis=0) for k in vars(fs[0])})
    # Unwrap the yaw across the seams so that smoothing later never sees a 2 pi jump.
    feet.yaw = np.unwrap(feet.yaw, axis=0)
    extras = {k: np.concatenate(v, axis=0) for k, v in (frame_extras or {}).items()}
    return BodyPlan(pelvis_m=cat(lambda p: p.pelvis_m), pelvis_rot=cat(lambda p: p.pelvis_rot), feet=feet,
                    upper=cat(lambda p: p.upper), gaze_yaw=np.unwrap(cat(lambda p: p.gaze_yaw)),
                    gaze_pitch=cat(lambda p: p.gaze_pitch), ground_m=cat(lambda p: p.ground_m),
                    knee_out_rad=cat(lambda p: p.knee_out()), noise=float(np.mean([p.noise for p in plans])),
                    extras=extras)
