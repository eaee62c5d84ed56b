"""The seeded personal style of a generated performer, and the context a kind is built in.

One seed is one person: every kind generated with the same seed shares the style (so ``mixed``
stays one person across its segments), while a second random stream, seeded by the seed and
the kind, makes the kind's own choices (rep counts, turn angles, pauses).
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass

import numpy as np

from poseaug_stream.body.skeleton import Skeleton
from poseaug_stream.data.procedural.feet import FootGeometry


@dataclass(frozen=True)
class Style:
    """How one generated person moves. Lengths in metres (already scaled to the body), angles in radians.

    Attributes:
        gait_width_m: lateral distance between the ankle centres while walking.
        toe_out_rad: extra outward turn of each foot while walking (the rest pose already has ~12 deg).
        arm_hang_rad: abduction of the hanging arms (clears the hips).
        elbow_rad: elbow flexion of relaxed arms.
        arm_swing: gain on the arm swing of locomotion.
        cadence: gain on step frequency; stride: gain on step length.
        trunk_lean_rad: forward lean of the trunk while walking.
        posture_rad: spine flexion at rest (slouch > 0).
        head_pitch_rad: habitual head pitch (looking down > 0).
        sway: gain on the pelvis' lateral sway towards the stance foot.
        clearance: gain on the swing foot's clearance.
        noise: gain on the small smooth per-joint noise.
        right_handed: which arm waves.
        heading_rad: the direction the person faces at the start.
    """

    gait_width_m: float
    toe_out_rad: float
    arm_hang_rad: float
    elbow_rad: float
    arm_swing: float
    cadence: float
    stride: float
    trunk_lean_rad: float
    posture_rad: float
    head_pitch_rad: float
    sway: float
    clearance: float
    noise: float
    right_handed: bool
    heading_rad: float


def draw_style(seed: int, scale: float) -> Style:
    """The style of person ``seed`` on a body of uniform ``scale`` (1 = SMPL mean shape)."""
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x5717E]))
    u = rng.uniform
    return Style(
        gait_width_m=float(u(0.13, 0.21)) * scale,
        toe_out_rad=float(np.radians(u(-3.0, 6.0))),
        arm_hang_rad=float(np.radians(u(9.0, 15.0))),
        elbow_rad=float(np.radians(u(8.0, 22.0))),
        arm_swing=float(u(0.7, 1.3)),
        cadence=float(u(0.93, 1.07)),
        stride=float(u(0.92, 1.08)),
        trunk_lean_rad=float(np.radians(u(1.0, 5.0))),
        posture_rad=float(np.radians(u(-2.0, 5.0))),
        head_pitch_rad=float(np.radians(u(-3.0, 6.0))),
        sway=float(u(0.5, 1.0)),
        clearance=float(u(0.85, 1.2)),
        noise=float(u(0.6, 1.4)),
        right_handed=bool(rng.random() < 0.85),
        heading_rad=float(u(-np.pi, np.pi)),
    )


def kind_rng(seed: int, kind: str, part: int = 0) -> np.random.Generator:
    """The random stream of one kind (and segment ``part`` of a ``mixed`` clip) for a seed."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), zlib.crc32(kind.encode()), int(part)]))


@dataclass(frozen=True)
class Context:
    """Everything a kind needs to design its motion.

    Attributes:
        t: (T,) frame times in seconds from 0; fps: frame rate in Hz.
        skeleton: the body; foot: its foot geometry; style: the person.
        rng: the kind's random stream.
        speed: tempo multiplier (1 = typical adult).
        stride_m: requested stride (two steps) in metres, or None for the kind's default.
    """

    t: np.ndarray
    fps: float
    skeleton: Skeleton
    foot: FootGeometry
    style: Style
    rng: np.random.Generator
    speed: float = 1.0
    stride_m: float | None = None

    @property
    def num_frames(self) -> int:
        return int(self.t.size)

    @property
    def duration_s(self) -> float:
        return self.num_frames / self.fps

    @property
    def scale(self) -> float:
        return self.skeleton.scale
