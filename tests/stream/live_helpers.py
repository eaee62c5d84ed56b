"""Shared pieces of the live-capture tests: small IMU clips and sessions, a pty link path."""

from __future__ import annotations

import numpy as np

from poseaug_stream.data.motion import MotionSequence
from poseaug_stream.data.imu_sequence import ImuSequence
from poseaug_stream.imu.synth import synthesize_imu


def tpose_motion(seconds: float = 4.0, fps: float = 60.0) -> MotionSequence:
    """An exact T-pose: every local rotation the identity (SMPL's rest pose)."""
    n = int(round(seconds * fps))
    return MotionSequence(rotations=np.tile(np.eye(3), (n, 24, 1, 1)), trans_m=np.zeros((n, 3)), fps=fps,
                          name="tpose_exact")


def walk_imu(seconds: float = 4.0, seed: int = 0) -> ImuSequence:
    """Sensor-frame virtual IMUs of a generated walk (six sites, gyro)."""
    from poseaug_stream.data.procedural import generate_motion

    return synthesize_imu(generate_motion("walk", seconds=seconds, seed=seed), frame="sensor")


def feed_flow(flow, imu: ImuSequence, start: int = 0, t0: float = 0.0):
    """Feed ``flow`` frames of ``imu`` from ``start`` (times from ``t0``); returns (calibration or
    None, frames used)."""
    for i in range(start, imu.num_frames):
        cal = flow.feed(t0 + i / imu.fps, imu.ori[i], imu.acc_m_s2[i])
        if cal is not None:
            return cal, i + 1
    return None, imu.num_frames
