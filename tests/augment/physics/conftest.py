"""Shared motions for the stage 2 tests (generated, seeded, short)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.ndimage import gaussian_filter1d

from poseaug_stream.augment.physics.model import build_body_model
from poseaug_stream.body.rotations import axis_angle_to_matrix
from poseaug_stream.data.motion import MotionSequence


def add_jitter(motion: MotionSequence, sigma_rad: float, seed: int = 0, smooth_frames: float = 1.0) -> MotionSequence:
    """Rotation noise on every joint but the root (a stand-in for VAE output), Gaussian-smoothed
    over ``smooth_frames`` (0: independent per frame, like the VAE's sampling noise)."""
    rng = np.random.default_rng(seed)
    noise = rng.normal(size=(motion.num_frames, 24, 3))
    if smooth_frames > 0:
        noise = gaussian_filter1d(noise, smooth_frames, axis=0)
    noise *= sigma_rad
    noise[:, 0] = 0.0
    return MotionSequence(axis_angle_to_matrix(noise) @ motion.rotations, motion.trans_m, motion.fps, motion.gender,
                          name=f"{motion.name}_jit", source=motion.source, extras=dict(motion.extras))


def jitter_times(motion: MotionSequence, factor: float, seed: int = 0) -> MotionSequence:
    """``motion`` with per-frame rotation noise scaled so that its jitter is ~``factor`` times
    the clean one (as stage 1's VAE output is: 2.4x in the paper, ~7x for ours so far)."""
    from poseaug_stream.augment.physics.optimize import motion_jitter

    clean = motion_jitter(motion)
    probe = 1e-3
    per_rad = np.sqrt(max(motion_jitter(add_jitter(motion, probe, seed, 0.0)) ** 2 - clean**2, 1e-24)) / probe
    return add_jitter(motion, np.sqrt(factor**2 - 1.0) * clean / per_rad, seed, 0.0)


@pytest.fixture(scope="session")
def body():
    return build_body_model()


@pytest.fixture(scope="session")
def generate():
    from poseaug_stream.data.procedural import generate_motion

    return generate_motion
