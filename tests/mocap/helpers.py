"""Small hand-made motions and a tiny TransPose config for the mocap tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from poseaug_stream.body.rotations import axis_angle_to_matrix
from poseaug_stream.data.motion import MotionSequence

TINY_HIDDEN = (16, 8, 16, 8, 16)


def swing_motion(seconds: float = 4.0, seed: int = 0, fps: float = 60.0) -> MotionSequence:
    """Smooth joint swings with a root walking forward along a seeded heading."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(seconds * fps)) / fps
    axis = rng.normal(size=(24, 3))
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    ang = rng.uniform(0.05, 0.6, (24, 1)) * np.sin(2 * np.pi * rng.uniform(0.4, 1.5, (24, 1)) * t + rng.uniform(0, 6, (24, 1)))
    aa = (ang[..., None] * axis[:, None]).transpose(1, 0, 2)
    heading = rng.uniform(0, 2 * np.pi)
    speed = rng.uniform(0.3, 1.2)
    trans = np.stack([np.sin(heading) * speed * t, 0.02 * np.sin(4 * np.pi * t), np.cos(heading) * speed * t], -1)
    return MotionSequence(axis_angle_to_matrix(aa), trans, fps, name=f"swing{seed}", source="test")


def write_swing_dataset(root: Path, n: int = 10, seconds: float = 4.0, split=(0.6, 0.2, 0.2)) -> Path:
    """A dataset folder of ``n`` swing motions (via the generated-set index writer)."""
    from poseaug_stream.data.procedural_dataset import write_motion_dataset

    write_motion_dataset(root, [swing_motion(seconds, seed=s) for s in range(n)], seed=0, split=split)
    return root
