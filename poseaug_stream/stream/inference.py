"""Frame-by-frame pose estimation for the live loop.

The pipeline talks to a :class:`PoseEstimator`: ``reset()`` and ``step(x72) -> PoseFrame``, one
call per 60 Hz frame, the recurrent state kept inside the estimator between calls. Two ship:

- :class:`OnnxPoseEstimator`: the online TransPose exported to ONNX
  (:class:`poseaug_stream.stream.onnx_runtime.OnnxPoseStreamer`, onnxruntime with one intra-op
  thread, LSTM states and translation carried between frames; no torch). ``models/transpose_online.onnx``.
- :class:`SensorBonePose`: no network; the six calibrated bone orientations are put on their
  joints and every other joint follows its parent. A debugging view of the raw sensors.

Input: the TransPose vector of one frame (:func:`~poseaug_stream.imu.transpose_input.transpose_input`
of the calibrated bone orientations and global free accelerations, root sensor last).
Output: SMPL-24 local rotations and the root translation (metres, Y up).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from poseaug_stream.body.skeleton import NUM_JOINTS, PARENTS
from poseaug_stream.imu.sites import load_sites
from poseaug_stream.imu.transpose_input import INPUT_SIZE, transpose_input
from poseaug_stream.stream.onnx_runtime import OnnxPoseStreamer
from poseaug_stream.errors import InputError
from poseaug_stream.utils.input_files import check_input_file

log = logging.getLogger(__name__)

#: The shipped online model ``poseaug stream`` uses unless told otherwise: trained on captured
#: motion (Bandai Namco datasets 1 and 2, so CC BY-NC 4.0: non-commercial) and generated motion;
#: ``GENERATED_ONLY_MODEL`` carries no data licence (models/*.md say how each scores).
DEFAULT_MODEL = Path(__file__).resolve().parents[2] / "models" / "transpose_online_captured.onnx"
GENERATED_ONLY_MODEL = DEFAULT_MODEL.with_name("transpose_online.onnx")


@dataclass(frozen=True)
class PoseFrame:
    """One estimated pose: ``local_rot`` (24, 3, 3) SMPL local rotations, ``trans`` (3,) root
    translation in metres (Y up), ``contact_prob`` (2,) [left, right] foot contact or None."""

    local_rot: np.ndarray
    trans: np.ndarray
    contact_prob: np.ndarray | None = None


class PoseEstimator(Protocol):
    """What the pipeline needs from a model: a stream that starts over on ``reset()`` and turns
    one (72,) float32 TransPose input into one :class:`PoseFrame` per ``step``."""

    name: str

    def reset(self) -> None: ...

    def step(self, x72: np.ndarray) -> PoseFrame: ...


def model_input(bone_ori: np.ndarray, acc_global_m_s2: np.ndarray) -> np.ndarray:
    """(6, 3, 3) calibrated bone orientations and (6, 3) global free accelerations (site order,
    pelvis last) -> (72,) float32 TransPose input."""
    return transpose_input(bone_ori, acc_global_m_s2).astype(np.float32)


class OnnxPoseEstimator:
    """The exported online TransPose (see :mod:`poseaug_stream.stream.onnx_runtime`)."""

    def __init__(self, model_path: str | Path, threads: int = 1, warmup: int = 3):
        self.streamer = OnnxPoseStreamer(model_path, threads=threads)
        self.path = Path(model_path)
        self._chunk = None  # the chunk companion: None = not looked for yet, False = none usable
        self.name = f"onnx:{self.path.name}"
        # onnxruntime allocates on its first runs; do that now, not on the first live frame
        x = model_input(np.tile(np.eye(3), (6, 1, 1)), np.zeros((6, 3)))
        for _ in range(warmup):
            self.streamer.step(x)
        self.streamer.reset()

    def reset(self) -> None:
        self.streamer.reset()

    def step(self, x72: np.ndarray) -> PoseFrame:
        out = self.streamer.step(x72)
        return PoseFrame(out.local_rot, out.trans, out.contact_prob)

    def step_many(self, x72: np.ndarray) -> list[PoseFrame]:
        """(T, 72) consecutive frames -> their T poses, the state carried past the last: one
        call of the chunk companion (:mod:`poseaug_stream.stream.onnx_chunk`) when the model
        has a usable one, else T calls of :meth:`step` (the same poses either way)."""
        x = np.asarray(x72, dtype=np.float32).reshape(-1, INPUT_SIZE)
        chunk = self._chunk_model()
        if chunk is None or not np.isfinite(x).all():  # a bad frame: step() raises for that frame alone
            return [self.step(f) for f in x]
        from poseaug_stream.stream.onnx_chunk import run_chunk

        out = run_chunk(chunk, self.streamer.live_state, x)
        return [PoseFrame(out.local_rot[i], out.trans[i], out.contact_prob[i]) for i in range(len(x))]

    def _chunk_model(self):
        """The chunk companion beside the model file, loaded on first use and checked against
        the per-frame model on a few frames (a stale or foreign companion is not used: logged)."""
        if self._chunk is None:
            self._chunk = False
            from poseaug_stream.stream.onnx_chunk import chunk_path, companion_problem, load_chunk_model

            path = chunk_path(self.path)
            if path.is_file():
                try:
                    chunk = load_chunk_model(path)
                except InputError as exc:
                    log.warning("not using the chunk model: %s", exc)
                else:
                    problem = companion_problem(chunk, self.streamer.model)
                    if problem:
                        log.warning("not using the chunk model %s: %s", path, problem)
                    else:
                        self._chunk = chunk
        return self._chunk or None


class SensorBonePose:
    """No network: each sensor's bone orientation on its joint, other joints following their
    parents (local identity). Shows what the sensors measure; translation stays 0."""

    name = "sensor-bones"

    def __init__(self) -> None:
        self._joints = [s.joint for s in load_sites()]

    def reset(self) -> None:
        pass

    def step(self, x72: np.ndarray) -> PoseFrame:
        x = np.asarray(x72, dtype=np.float64).reshape(INPUT_SIZE)
        rel = x[18:].reshape(6, 3, 3)
        root = rel[5]
        measured = {self._joints[i]: root @ rel[i] for i in range(5)}
        measured[self._joints[5]] = root
        glob = np.empty((NUM_JOINTS, 3, 3))
        local = np.empty((NUM_JOINTS, 3, 3))
        for j in range(NUM_JOINTS):
            parent = glob[PARENTS[j]] if j else np.eye(3)
            glob[j] = measured.get(j, parent)
            local[j] = parent.T @ glob[j]
        return PoseFrame(local.astype(np.float32), np.zeros(3, np.float32), None)


def load_estimator(model: str | Path | None, threads: int = 1) -> PoseEstimator | None:
    """``None`` -> the shipped model when present, else :class:`SensorBonePose` (logged);
    ``"none"`` or ``"sensors"`` -> :class:`SensorBonePose`; ``"off"`` -> None (no poses: stream
    and record the IMU only, e.g. fewer than six sensors); a path -> :class:`OnnxPoseEstimator`."""
    if str(model) == "off":
        return None
    if model is None:
        if DEFAULT_MODEL.is_file():
            return OnnxPoseEstimator(DEFAULT_MODEL, threads)
        log.warning("no model given and %s is missing: showing raw sensor bones (no network)", DEFAULT_MODEL)
        return SensorBonePose()
    if str(model) in ("none", "sensors"):
        return SensorBonePose()
    return OnnxPoseEstimator(check_input_file(model, "model file"), threads)
