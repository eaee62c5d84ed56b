"""A lower-latency copy of a streaming export: the LSTM weights as int8 (dynamic quantization).

Why: per live frame the online TransPose reads its 2.5 M LSTM weights once (a matrix-vector
product per gate, batch 1), 10 MB in float32, more than this class of machine keeps in its
per-core cache between two 60 Hz frames, so the model step is bound by memory traffic, and
the more so after the 16 ms idle between frames (BENCHMARKS.md, "Live latency per stage").
int8 weights are 4x smaller. Only the LSTMs are quantized: they hold all but a few thousand of
the parameters, and quantizing the small linear layers too (their activations are quantized
per frame) made the output jitter 1.5x on dataset-1 validation for no latency gain.

The scheme is onnxruntime's dynamic quantization (``DynamicQuantizeLSTM``): int8 weights with
one scale per output channel, activations quantized per call. The float16 casts of a
``--float16`` export are folded into float32 first (onnxruntime's basic optimisation level,
which is hardware independent). The copy keeps every ``poseaug.*`` metadata key and adds
``poseaug.quantized`` (the scheme) and ``poseaug.quantized_from`` (the source file's name and
SHA-256), so a card can say exactly what it was made from. Accuracy is not guaranteed by the
scheme: the model card of each shipped copy has its own metrics, made by
``benchmarks/model_cards.py`` like every other model's.

No torch: onnx and onnxruntime only.
"""

from __future__ import annotations

import hashlib
import logging
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from poseaug_stream.errors import InputError
from poseaug_stream.imu.transpose_input import plausible_transpose_input
from poseaug_stream.stream.onnx_runtime import OnnxPoseStreamer, load_model
from poseaug_stream.utils.atomic import atomic_write_bytes

QUANTIZED_KEY = "poseaug.quantized"
QUANTIZED_FROM_KEY = "poseaug.quantized_from"
SCHEME = "int8 LSTM weights per output channel, dynamic activations (onnxruntime DynamicQuantizeLSTM)"


@dataclass(frozen=True)
class QuantizeReport:
    """What :func:`quantize_lstm_int8` wrote and how far its outputs are from the source's
    over ``parity_frames`` frames of a plausible stream (max abs differences)."""

    path: Path
    size_bytes: int
    source_size_bytes: int
    quantized_lstms: int
    parity_frames: int
    parity_rot_max_abs: float
    parity_trans_max_abs: float

    def as_json(self) -> dict[str, Any]:
        return {"path": str(self.path), "size_bytes": self.size_bytes, "source_size_bytes": self.source_size_bytes,
                "quantized_lstms": self.quantized_lstms, "parity_frames": self.parity_frames,
                "parity_rot_max_abs": self.parity_rot_max_abs, "parity_trans_max_abs": self.parity_trans_max_abs,
                "scheme": SCHEME}


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def parity(source: str | Path, other: str | Path, frames: int, seed: int = 0) -> tuple[float, float]:
    """Max abs difference of local rotations and of translations between two streaming exports
    run frame by frame from a zero state over ``frames`` frames of a plausible stream."""
    a, b = OnnxPoseStreamer(source), OnnxPoseStreamer(other)
    rot = tr = 0.0
    for frame in plausible_transpose_input(frames, seed):
        x, y = a.step(frame), b.step(frame)
        rot = max(rot, float(np.abs(x.local_rot - y.local_rot).max()))
        tr = max(tr, float(np.abs(x.trans - y.trans).max()))
    return rot, tr


def quantize_lstm_int8(source: str | Path, output: str | Path, *, parity_frames: int = 600) -> QuantizeReport:
    """Write ``output``: ``source`` (a streaming export of ``poseaug transpose export-onnx``) with
    int8 LSTM weights (module docstring). A file that is not such an export, or is already
    quantized, is an :class:`InputError` naming it; ``output`` is written atomically."""
    import onnx
    import onnxruntime as ort
    from onnxruntime.quantization import QuantType, quantize_dynamic

    model = load_model(source)  # validates: a poseaug streaming export, graph and metadata agree
    src = model.path
    if QUANTIZED_KEY in model.metadata:
        raise InputError(src, QUANTIZED_KEY, f"is already quantized ({model.metadata[QUANTIZED_KEY]})")
    output = Path(output)
    if output.resolve() == src.resolve():
        raise InputError(output, None, "the output must not overwrite the source model")
    with tempfile.TemporaryDirectory(prefix="poseaug_quantize_") as tmp:
        folded, quantized = Path(tmp) / "float32.onnx", Path(tmp) / "int8.onnx"
        so = ort.SessionOptions()
        so.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_BASIC  # folds the float16 casts
        so.optimized_model_filepath = str(folded)
        so.log_severity_level = 3
        ort.InferenceSession(str(src), so, providers=["CPUExecutionProvider"])
        root = logging.getLogger()
        level = root.level
        root.setLevel(logging.ERROR)  # onnxruntime logs a "consider pre-processing" hint meant for CNNs
        try:
            quantize_dynamic(str(folded), str(quantized), weight_type=QuantType.QInt8,
                             op_types_to_quantize=["LSTM"], per_channel=True)
        finally:
            root.setLevel(level)
        proto = onnx.load(str(quantized))
    lstms = sum(1 for n in proto.graph.node if n.op_type == "DynamicQuantizeLSTM")
    if lstms == 0 or any(n.op_type == "LSTM" for n in proto.graph.node):
        raise InputError(src, "graph", f"onnxruntime quantized {lstms} LSTM nodes and left others in float")
    meta = {p.key: p.value for p in proto.metadata_props}
    missing = sorted(set(model.metadata) - set(meta))
    if missing:  # the runtime needs every poseaug.* key; never ship a copy that lost one
        raise InputError(src, "metadata", f"quantization dropped the keys {missing[:4]}")
    meta.update({QUANTIZED_KEY: SCHEME, QUANTIZED_FROM_KEY: f"{src.name} sha256:{_sha256(src)}",
                 "poseaug.float16_weights": "false"})  # the non-LSTM weights are float32 after folding
    del proto.metadata_props[:]
    for k in sorted(meta):
        proto.metadata_props.add(key=k, value=meta[k])
    data = proto.SerializeToString()
    atomic_write_bytes(output, data)
    load_model(output)  # the copy must open as a streaming model, as the live side will open it
    rot, tr = parity(src, output, parity_frames)
    return QuantizeReport(output, len(data), src.stat().st_size, lstms, parity_frames, rot, tr)
