"""Test doubles of :class:`poseaug_stream.stream.inference.PoseEstimator`.

``RecurrentDouble`` is deterministic and *stateful* like the ONNX TransPose: its output
depends on every input since the last ``reset()`` (an exponential moving average of the input,
turned into rotations), so tests can tell whether the live loop keeps, resets or reorders state.
"""

from __future__ import annotations

import numpy as np

from poseaug_stream.body.rotations import axis_angle_to_matrix
from poseaug_stream.stream.inference import PoseFrame


class RecurrentDouble:
    """A stateful stand-in for the online model: ``h = a h + (1 - a) x``; pose from ``h``."""

    name = "recurrent-double"

    def __init__(self, alpha: float = 0.9):
        self.alpha = alpha
        self.steps = 0
        self.resets = 0
        self.inputs: list[np.ndarray] = []
        self._h = np.zeros(72)

    def reset(self) -> None:
        self._h = np.zeros(72)
        self.resets += 1

    def step(self, x72: np.ndarray) -> PoseFrame:
        x = np.asarray(x72, np.float64).reshape(72)
        self.inputs.append(x.copy())
        self._h = self.alpha * self._h + (1.0 - self.alpha) * x
        self.steps += 1
        aa = np.resize(self._h, 72).reshape(24, 3) * 0.5
        return PoseFrame(axis_angle_to_matrix(aa).astype(np.float32), self._h[:3].astype(np.float32),
                         np.full(2, 0.5, np.float32))


def run_offline(estimator, inputs: np.ndarray) -> np.ndarray:
    """(T, 72) -> (T, 24, 3, 3): a fresh pass of ``estimator`` over ``inputs``."""
    estimator.reset()
    return np.stack([estimator.step(x).local_rot for x in inputs])


class ChunkingDouble(RecurrentDouble):
    """:class:`RecurrentDouble` with ``step_many`` (as the ONNX estimator with a chunk model):
    records the size of every chunk it is given."""

    name = "chunking-double"

    def __init__(self, alpha: float = 0.9):
        super().__init__(alpha)
        self.chunks: list[int] = []

    def step_many(self, x72: np.ndarray) -> list[PoseFrame]:
        x = np.asarray(x72).reshape(-1, 72)
        self.chunks.append(len(x))
        return [self.step(f) for f in x]
