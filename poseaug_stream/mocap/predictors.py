"""What evaluation runs: a model behind one interface, whether it is torch weights or an ONNX file.

``evaluate_items`` scores anything with ``fps``, ``name`` and ``predict(imu) -> PoseSequence``, so a
model card's rows can be re-made from the shipped ``.onnx`` itself (frame by frame, exactly as
``poseaug stream`` runs it), not only from a training checkpoint that is not shipped.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Protocol

import numpy as np


class SequencePredictor(Protocol):
    """A pose model as evaluation sees it: (T, 72) TransPose input -> a :class:`PoseSequence`."""

    fps: float
    name: str

    def predict(self, imu: np.ndarray):  # -> poseaug_stream.mocap.model.PoseSequence
        ...


class TorchPredictor:
    """A :class:`~poseaug_stream.mocap.model.TransPoseNet` run over the whole sequence at once."""

    def __init__(self, net, name: str = "torch"):
        self.net = net
        self.fps = float(net.config.fps)
        self.name = name

    def predict(self, imu: np.ndarray):
        from poseaug_stream.mocap.model import predict_sequence

        return predict_sequence(self.net, imu)


class OnnxPredictor:
    """An exported per-frame ONNX model, stepped frame by frame from a zero state per sequence."""

    def __init__(self, path: str | Path, threads: int = 1):
        from poseaug_stream.mocap.onnx_export import OnnxPoseStreamer

        self.streamer = OnnxPoseStreamer(path, threads=threads)
        self.fps = float(self.streamer.config.fps)
        self.name = str(path)
        self.path = Path(path)

    @property
    def training(self) -> dict[str, Any]:
        """The training record the export stored (``poseaug.training``), ``{}`` when absent; read
        through the same validated metadata reader as the rest of the file's metadata."""
        from poseaug_stream.utils.model_metadata import MetadataReader

        return MetadataReader(self.path, self.streamer.metadata, "ONNX metadata").json("poseaug.training", default={})

    def predict(self, imu: np.ndarray):
        from poseaug_stream.mocap.model import PoseSequence

        x = np.asarray(imu, dtype=np.float32)
        if x.ndim != 2 or x.shape[1] != 72:
            raise ValueError(f"imu input must be (T, 72), got {x.shape}")
        self.streamer.reset()
        rot = np.empty((len(x), 24, 3, 3), dtype=np.float32)
        trans = np.empty((len(x), 3), dtype=np.float32)
        contact = np.empty((len(x), 2), dtype=np.float32)
        for t in range(len(x)):
            out = self.streamer.step(x[t])
            rot[t], trans[t], contact[t] = out.local_rot, out.trans, out.contact_prob
        return PoseSequence(rot, trans, contact)


def as_predictor(model) -> SequencePredictor:
    """``model`` if it already is a predictor, else a TransPoseNet wrapped in :class:`TorchPredictor`."""
    if hasattr(model, "predict") and hasattr(model, "fps"):
        return model
    return TorchPredictor(model)
