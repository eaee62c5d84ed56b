"""The online TransPose as a per-frame ONNX graph, and the small class that streams it.

onnxruntime sessions are stateless, so the graph is :func:`poseaug_stream.mocap.model.step`
with every piece of the stream state as an explicit input and output (batch of one stream):

=======================  ===============  ==================================================
input / output           shape            meaning
=======================  ===============  ==================================================
``imu``                  (1, 72)          TransPose input of one frame (imu/transpose_input.py)
``in.h.<stage>``,        (layers, 1, H)   LSTM hidden / cell state of each stage
``in.c.<stage>``
``in.last_feet``         (1, 2, 3)        previous toe positions relative to the root, metres
``in.trans``             (1, 3)           translation so far, metres (SMPL trans, Y up)
``in.started``           (1, 1)           0 before the first frame, then 1
``local_rot``            (1, 24, 3, 3)    local joint rotations, SMPL order (out)
``contact_prob``         (1, 2)           [left, right] foot contact probability (out)
``out.<state>``          as ``in.<state>``  the next state; ``out.trans`` is this frame's translation
=======================  ===============  ==================================================

The model's config and the state layout are in the ONNX metadata (``poseaug.*`` keys).
The runtime (:class:`OnnxPoseStreamer`, the state layout) is torch-free, in
:mod:`poseaug_stream.stream.onnx_runtime`; this module exports and checks parity.
``float16=True`` stores the weights as float16 (computation stays float32: each weight is cast
back once, at session start, by constant folding): the network is first rounded to
float16-representable weights, so the float16 file computes exactly what the rounded torch
model computes, and parity is checked against that.
"""

from __future__ import annotations

import io
import json
import logging
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from poseaug_stream.errors import InputError
from poseaug_stream.imu.transpose_input import INPUT_SIZE, plausible_transpose_input as plausible_imu  # noqa: F401
from poseaug_stream.mocap.model import (STAGE_NAMES, StreamState, TransPoseNet, feet_positions, fused_velocity,
                                        initial_state, reduced_to_local, step)
# The runtime that reads these files is torch-free (the live side); re-exported so the names
# this module used to define keep working.
from poseaug_stream.stream.onnx_runtime import (  # noqa: F401
    ONNX_FORMAT, OnnxPoseStreamer, StreamFrame, _check_graph, _check_state, session_options, state_names, state_shapes,
)
from poseaug_stream.stream.onnx_chunk import CHUNK_FORMAT, chunk_path  # noqa: F401
from poseaug_stream.utils.atomic import atomic_write_bytes

log = logging.getLogger(__name__)

OPSET = 17
PARITY_TOLERANCE = 1e-4  # max abs difference of rotation-matrix entries, onnxruntime vs torch
_MIN_FP16_ELEMENTS = 64  # small constants stay float32 (no size to gain)


def _flatten_state(state: StreamState) -> list[torch.Tensor]:
    out = []
    for s in STAGE_NAMES:
        out.extend(state.rnn[s])
    return out + [state.last_feet, state.trans, state.started]


def _unflatten_state(values: list[torch.Tensor]) -> StreamState:
    rnn = {s: (values[2 * i], values[2 * i + 1]) for i, s in enumerate(STAGE_NAMES)}
    k = 2 * len(STAGE_NAMES)
    return StreamState(rnn, values[k], values[k + 1], values[k + 2])


class StepGraph(nn.Module):
    """:func:`step` with the state flattened into positional tensors (what the exporter traces)."""

    def __init__(self, net: TransPoseNet):
        super().__init__()
        self.net = net

    def forward(self, imu: torch.Tensor, *state: torch.Tensor):
        out, new = step(self.net, _unflatten_state(list(state)), imu)
        return (out.local_rot, out.contact_prob, *_flatten_state(new))


class ChunkGraph(nn.Module):
    """:func:`step` over T frames at once (what ``export_chunk_onnx`` traces): the LSTMs run
    the whole chunk in one call, the kinematics are batched over T. The floor-constrained
    translation is a scan over frames, left to the runtime (a few flops per frame): the graph
    gives each frame's feet and fused velocity instead."""

    def __init__(self, net: TransPoseNet):
        super().__init__()
        self.net = net

    def forward(self, imu: torch.Tensor, *state: torch.Tensor):
        k = 2 * len(STAGE_NAMES)
        rnn = {s: (state[2 * i], state[2 * i + 1]) for i, s in enumerate(STAGE_NAMES)}
        last_feet, started = state[k], state[k + 1]
        out, new = self.net(imu.unsqueeze(0), rnn)
        root_rot = imu[:, -9:].unflatten(-1, (3, 3))
        local = reduced_to_local(out.rot6d[0], root_rot)
        feet = feet_positions(local, self.net.offsets_m)
        first = last_feet[0] * started + feet[0] * (1.0 - started)  # no previous frame: the feet have not moved
        last = torch.cat([first.unsqueeze(0), feet[:-1]], dim=0)
        vel = fused_velocity(feet, last, out.contact_logit[0], out.velocity[0], root_rot, self.net.config)
        flat = [t for s in STAGE_NAMES for t in new[s]]
        return (local, torch.sigmoid(out.contact_logit[0]), feet, vel, *flat)


def float16_rounded(net: TransPoseNet) -> TransPoseNet:
    """A copy of ``net`` whose parameters and buffers are rounded to float16 values (kept float32)."""
    copy = TransPoseNet(net.config)
    copy.load_state_dict({k: v.to(torch.float16).to(v.dtype) if v.is_floating_point() else v
                          for k, v in net.state_dict().items()})
    return copy.eval()


def _weights_to_float16(model) -> int:
    """Store float32 initializers that are exactly float16 values as float16 + a Cast; returns bytes saved."""
    import onnx
    from onnx import helper, numpy_helper

    graph = model.graph
    keep, casts, saved = [], [], 0
    for init in graph.initializer:
        arr = numpy_helper.to_array(init)
        if arr.dtype == np.float32 and arr.size >= _MIN_FP16_ELEMENTS:
            half = arr.astype(np.float16)
            if np.array_equal(half.astype(np.float32), arr):
                keep.append(numpy_helper.from_array(half, init.name + "__fp16"))
                casts.append(helper.make_node("Cast", [init.name + "__fp16"], [init.name], to=onnx.TensorProto.FLOAT,
                                              name=init.name + "__cast"))
                saved += arr.nbytes // 2
                continue
        keep.append(init)
    del graph.initializer[:]
    graph.initializer.extend(keep)
    nodes = list(graph.node)
    del graph.node[:]
    graph.node.extend(casts + nodes)
    return saved


@dataclass
class ExportReport:
    path: Path
    size_bytes: int
    float16: bool
    parity_rot_max_abs: float
    parity_trans_max_abs: float
    parity_frames: int

    def as_json(self) -> dict[str, Any]:
        return {"path": str(self.path), "size_bytes": self.size_bytes, "float16": self.float16,
                "parity_rot_max_abs": self.parity_rot_max_abs, "parity_trans_max_abs": self.parity_trans_max_abs,
                "parity_frames": self.parity_frames}


def _reference(net: TransPoseNet, float16: bool) -> TransPoseNet:
    """The network the file will compute: ``net`` on the CPU in eval mode, its weights rounded
    to float16 values first when ``float16`` (parity is checked against this)."""
    if net.config.variant != "online":
        raise InputError(None, "variant", "only the online model streams frame by frame; train with --variant online")
    ref = float16_rounded(net) if float16 else TransPoseNet(net.config)
    if not float16:
        ref.load_state_dict(net.state_dict())
    return ref.cpu().eval()


def _trace(graph: nn.Module, example: tuple, **names: Any):
    import onnx

    buf = io.BytesIO()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the TorchScript exporter's deprecation and LSTM batch notes
        torch.onnx.export(graph.eval(), example, buf, dynamo=False, opset_version=OPSET, do_constant_folding=True,
                          **names)
    return onnx.load_from_string(buf.getvalue())


def _write(model, path: str | Path, meta: dict[str, str], float16: bool) -> tuple[Path, int]:
    """float16 storage, metadata, checker, atomic write; returns (path, bytes)."""
    import onnx

    if float16:
        _weights_to_float16(model)
    for k, v in meta.items():
        model.metadata_props.add(key=k, value=v)
    onnx.checker.check_model(model)
    data = model.SerializeToString()
    path = Path(path)
    atomic_write_bytes(path, data)
    return path, len(data)


def export_onnx(net: TransPoseNet, path: str | Path, *, float16: bool = False, parity_frames: int = 300,
                metadata: dict[str, str] | None = None) -> ExportReport:
    """Export the online ``net`` as a per-frame graph to ``path`` (atomically) and check parity:
    onnxruntime vs torch frame by frame over ``parity_frames`` frames of a plausible IMU stream;
    raises ``RuntimeError`` when rotations differ by more than :data:`PARITY_TOLERANCE`."""
    ref = _reference(net, float16)
    state = initial_state(ref)
    names = state_names(ref.config)
    model = _trace(StepGraph(ref), (torch.zeros(1, INPUT_SIZE), *_flatten_state(state)),
                   input_names=["imu"] + [f"in.{n}" for n in names],
                   output_names=["local_rot", "contact_prob"] + [f"out.{n}" for n in names])
    meta = {"poseaug.format": ONNX_FORMAT, "poseaug.config": json.dumps(ref.config.as_json(), sort_keys=True),
            "poseaug.state": json.dumps({n: list(t.shape) for n, t in zip(names, _flatten_state(state))}),
            "poseaug.float16_weights": str(bool(float16)).lower(),
            "poseaug.conventions": "imu: TransPose input (acc/30 in the root frame, rotations relative to the "
                                   "root, root last); local_rot: SMPL-24 local rotations; trans: metres, Y up, 60 Hz",
            **(metadata or {})}
    path, size = _write(model, path, meta, float16)
    rot, tr = check_parity(ref, path, plausible_imu(parity_frames))
    if rot > PARITY_TOLERANCE:
        raise RuntimeError(f"ONNX parity failed: rotations differ by {rot:.3g} > {PARITY_TOLERANCE}")
    log.info("exported %s (%.2f MB), parity rot %.2g trans %.2g", path, size / 1e6, rot, tr)
    return ExportReport(path, size, float16, rot, tr, parity_frames)


def export_chunk_onnx(net: TransPoseNet, path: str | Path, *, float16: bool = False, parity_frames: int = 300,
                      metadata: dict[str, str] | None = None) -> ExportReport:
    """Export the online ``net`` as a chunk graph (:class:`ChunkGraph`: T frames per call, for
    offline replay at full speed) to ``path`` (atomically), the companion of the per-frame file
    (same weights, same state layout: a stream can switch between them between frames).
    Parity: the chunk runtime against torch :func:`step` frame by frame, over chunks of uneven
    sizes; raises ``RuntimeError`` beyond :data:`PARITY_TOLERANCE`."""
    ref = _reference(net, float16)
    state = initial_state(ref)
    rnn_names = [f"{hc}.{s}" for s in STAGE_NAMES for hc in ("h", "c")]
    example = (torch.zeros(8, INPUT_SIZE), *[t for s in STAGE_NAMES for t in state.rnn[s]], state.last_feet,
               state.started)
    model = _trace(ChunkGraph(ref), example,
                   input_names=["imu"] + [f"in.{n}" for n in rnn_names] + ["in.last_feet", "in.started"],
                   output_names=["local_rot", "contact_prob", "feet", "vel"] + [f"out.{n}" for n in rnn_names],
                   dynamic_axes={n: {0: "frames"} for n in ("imu", "local_rot", "contact_prob", "feet", "vel")})
    meta = {"poseaug.format": CHUNK_FORMAT, "poseaug.config": json.dumps(ref.config.as_json(), sort_keys=True),
            "poseaug.floor_y": repr(float(ref.floor_y)), "poseaug.float16_weights": str(bool(float16)).lower(),
            **(metadata or {})}
    path, size = _write(model, path, meta, float16)
    rot, tr = check_chunk_parity(ref, path, plausible_imu(parity_frames))
    if rot > PARITY_TOLERANCE:
        raise RuntimeError(f"ONNX chunk parity failed: rotations differ by {rot:.3g} > {PARITY_TOLERANCE}")
    return ExportReport(path, size, float16, rot, tr, parity_frames)


@torch.no_grad()
def check_chunk_parity(net: TransPoseNet, chunk_file: str | Path, imu: np.ndarray) -> tuple[float, float]:
    """Max abs difference of local rotations and translations, torch :func:`step` frame by frame
    vs the chunk runtime over chunks of 1, 7, 64, ... frames (state carried across chunks)."""
    from poseaug_stream.stream.onnx_chunk import load_chunk_model, run_chunk

    chunk = load_chunk_model(chunk_file)
    h = chunk.new_state()
    state = initial_state(net)
    rot = tr = 0.0
    sizes, i, k = (1, 7, 64, 3), 0, 0
    while i < len(imu):
        block = imu[i:i + sizes[k % len(sizes)]]
        got = run_chunk(chunk, h, block)
        for j, frame in enumerate(block):
            out, state = step(net, state, torch.from_numpy(frame).unsqueeze(0))
            rot = max(rot, float(np.abs(out.local_rot[0].numpy() - got.local_rot[j]).max()))
            tr = max(tr, float(np.abs(out.trans[0].numpy() - got.trans[j]).max()))
        i += len(block)
        k += 1
    return rot, tr


@torch.no_grad()
def check_parity(net: TransPoseNet, onnx_path: str | Path, imu: np.ndarray) -> tuple[float, float]:
    """Max abs difference of local rotations and of translations, torch :func:`step` vs the ONNX
    graph, both run frame by frame over ``imu`` (T, 72)."""
    streamer = OnnxPoseStreamer(onnx_path)
    state = initial_state(net)
    rot = tr = 0.0
    for frame in imu:
        out, state = step(net, state, torch.from_numpy(frame).unsqueeze(0))
        o = streamer.step(frame)
        rot = max(rot, float(np.abs(out.local_rot[0].numpy() - o.local_rot).max()))
        tr = max(tr, float(np.abs(out.trans[0].numpy() - o.trans).max()))
    return rot, tr
