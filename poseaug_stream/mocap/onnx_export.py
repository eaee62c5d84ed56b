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
:class:`OnnxPoseStreamer` keeps the state between calls. ``float16=True`` stores the weights as
float16 (computation stays float32: each weight is cast back once, at session start, by constant
folding): the network is first rounded to float16-representable weights, so the float16 file
computes exactly what the rounded torch model computes, and parity is checked against that.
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
from poseaug_stream.imu.transpose_input import INPUT_SIZE
from poseaug_stream.mocap.model import STAGE_NAMES, STAGES, StreamState, TransPoseConfig, TransPoseNet, initial_state, step
from poseaug_stream.utils.atomic import atomic_write_bytes
from poseaug_stream.utils.input_files import check_input_file
from poseaug_stream.utils.model_metadata import MetadataReader

log = logging.getLogger(__name__)

ONNX_FORMAT = "poseaug_stream.transpose_onnx"
OPSET = 17
PARITY_TOLERANCE = 1e-4  # max abs difference of rotation-matrix entries, onnxruntime vs torch
_MIN_FP16_ELEMENTS = 64  # small constants stay float32 (no size to gain)


def state_names(config: TransPoseConfig) -> list[str]:
    """State entries in graph order (without the ``in.``/``out.`` prefix)."""
    return [f"{hc}.{s}" for s in STAGE_NAMES for hc in ("h", "c")] + ["last_feet", "trans", "started"]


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


def export_onnx(net: TransPoseNet, path: str | Path, *, float16: bool = False, parity_frames: int = 300,
                metadata: dict[str, str] | None = None) -> ExportReport:
    """Export the online ``net`` as a per-frame graph to ``path`` (atomically) and check parity:
    onnxruntime vs torch frame by frame over ``parity_frames`` frames of a plausible IMU stream;
    raises ``RuntimeError`` when rotations differ by more than :data:`PARITY_TOLERANCE`."""
    import onnx

    if net.config.variant != "online":
        raise InputError(None, "variant", "only the online model streams frame by frame; train with --variant online")
    ref = float16_rounded(net) if float16 else TransPoseNet(net.config)
    if not float16:
        ref.load_state_dict(net.state_dict())
    ref = ref.cpu().eval()
    graph = StepGraph(ref).eval()
    state = initial_state(ref)
    example = (torch.zeros(1, INPUT_SIZE), *_flatten_state(state))
    names = state_names(ref.config)
    buf = io.BytesIO()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the TorchScript exporter's deprecation and LSTM batch notes
        torch.onnx.export(graph, example, buf, dynamo=False, opset_version=OPSET, do_constant_folding=True,
                          input_names=["imu"] + [f"in.{n}" for n in names],
                          output_names=["local_rot", "contact_prob"] + [f"out.{n}" for n in names])
    model = onnx.load_from_string(buf.getvalue())
    if float16:
        _weights_to_float16(model)
    meta = {"poseaug.format": ONNX_FORMAT, "poseaug.config": json.dumps(ref.config.as_json(), sort_keys=True),
            "poseaug.state": json.dumps({n: list(t.shape) for n, t in zip(names, _flatten_state(state))}),
            "poseaug.float16_weights": str(bool(float16)).lower(),
            "poseaug.conventions": "imu: TransPose input (acc/30 in the root frame, rotations relative to the "
                                   "root, root last); local_rot: SMPL-24 local rotations; trans: metres, Y up, 60 Hz",
            **(metadata or {})}
    for k, v in meta.items():
        model.metadata_props.add(key=k, value=v)
    onnx.checker.check_model(model)
    data = model.SerializeToString()
    path = Path(path)
    atomic_write_bytes(path, data)
    rot, tr = check_parity(ref, path, plausible_imu(parity_frames))
    if rot > PARITY_TOLERANCE:
        raise RuntimeError(f"ONNX parity failed: rotations differ by {rot:.3g} > {PARITY_TOLERANCE}")
    log.info("exported %s (%.2f MB), parity rot %.2g trans %.2g", path, len(data) / 1e6, rot, tr)
    return ExportReport(path, len(data), float16, rot, tr, parity_frames)


def plausible_imu(frames: int, seed: int = 0) -> np.ndarray:
    """(frames, 72) TransPose input of six sensors turning smoothly and accelerating mildly."""
    from poseaug_stream.body.rotations import axis_angle_to_matrix
    from poseaug_stream.imu.transpose_input import transpose_input

    rng = np.random.default_rng(seed)
    t = np.arange(frames)[:, None, None] / 60.0
    aa = rng.normal(0, 0.6, (1, 6, 3)) * np.sin(2 * np.pi * rng.uniform(0.3, 1.5, (1, 6, 1)) * t + rng.uniform(0, 6, (1, 6, 1)))
    acc = rng.normal(0, 3.0, (1, 6, 3)) * np.cos(2 * np.pi * rng.uniform(0.5, 2.0, (1, 6, 1)) * t)
    return transpose_input(axis_angle_to_matrix(aa), acc).astype(np.float32)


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


# ---------------------------------------------------------------------------------------------
# Running the graph


def session_options(threads: int = 1):
    """onnxruntime options for low, steady per-frame latency: one intra-op thread (no thread
    pool hand-offs), sequential execution, all graph optimisations (the float16 casts fold away)."""
    import onnxruntime as ort

    so = ort.SessionOptions()
    so.intra_op_num_threads = int(threads)
    so.inter_op_num_threads = 1
    so.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    so.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    so.log_severity_level = 3
    return so


def state_shapes(config: TransPoseConfig) -> dict[str, tuple[int, ...]]:
    """The stream state's entries and shapes (batch of one) that ``config`` implies."""
    out: dict[str, tuple[int, ...]] = {}
    for spec, h in zip(STAGES, config.hidden):
        for hc in ("h", "c"):
            out[f"{hc}.{spec.name}"] = (config.num_layers, 1, h)
    return {**out, "last_feet": (1, 2, 3), "trans": (1, 3), "started": (1, 1)}


def _check_state(doc: Any, config: TransPoseConfig) -> dict[str, tuple[int, ...]]:
    """``poseaug.state`` must list exactly the entries and shapes the config implies (so the
    buffers allocated from it are as small as the model)."""
    want = state_shapes(config)
    if not isinstance(doc, dict):
        raise ValueError(f"must be a JSON object of entry -> shape, got {type(doc).__name__}")
    if set(doc) != set(want):
        raise ValueError(f"entries {sorted(doc)[:8]} are not those of the config {sorted(want)}")
    for name, shape in want.items():
        got = doc[name]
        if not (isinstance(got, list) and tuple(got) == shape):
            raise ValueError(f"{name} has shape {str(got)[:40]}, the config implies {list(shape)}")
    return want


def _check_graph(path: Path, session, shapes: dict[str, tuple[int, ...]]) -> None:
    """The graph's inputs and outputs must be the ones the streamer binds, with those shapes."""
    want_in = {"imu": (1, INPUT_SIZE), **{f"in.{n}": s for n, s in shapes.items()}}
    want_out = {"local_rot": (1, 24, 3, 3), "contact_prob": (1, 2), **{f"out.{n}": s for n, s in shapes.items()}}
    for kind, got, want in (("input", session.get_inputs(), want_in), ("output", session.get_outputs(), want_out)):
        have = {a.name: a for a in got}
        for name, shape in want.items():
            if name not in have:
                raise InputError(path, "graph", f"has no {kind} {name!r} (not a poseaug streaming export)")
            dims = tuple(have[name].shape)
            if have[name].type != "tensor(float)" or len(dims) != len(shape) or any(
                    isinstance(d, int) and d != w for d, w in zip(dims, shape)):
                raise InputError(path, "graph", f"{kind} {name!r} is {have[name].type} {list(dims)}, "
                                 f"expected tensor(float) {list(shape)}")


@dataclass
class StreamFrame:
    """One output frame: local_rot (24, 3, 3), trans (3,) metres, contact_prob (2,) [left, right]."""

    local_rot: np.ndarray
    trans: np.ndarray
    contact_prob: np.ndarray


class OnnxPoseStreamer:
    """Runs an exported online TransPose one frame at a time, keeping its state.

    >>> streamer = OnnxPoseStreamer("models/transpose_online.onnx")
    >>> frame = streamer.step(imu72)               # (72,) TransPose input of one frame, 60 Hz
    >>> frame.local_rot, frame.trans               # (24, 3, 3), (3,)
    >>> streamer.reset()                           # a new stream (e.g. after recalibration)
    """

    def __init__(self, model_path: str | Path, *, threads: int = 1):
        import onnxruntime as ort

        path = check_input_file(model_path, "model file")
        try:
            self.session = ort.InferenceSession(str(path), session_options(threads), providers=["CPUExecutionProvider"])
        except Exception as exc:  # onnxruntime raises its own types for unreadable models
            raise InputError(path, None, f"not a loadable ONNX model ({str(exc).splitlines()[0][:200]})") from None
        meta = MetadataReader(path, self.session.get_modelmeta().custom_metadata_map, "ONNX metadata")
        meta.require("poseaug.format", ONNX_FORMAT, hint=" (not a TransPose streaming model)")
        self.config = meta.parsed("poseaug.config", TransPoseConfig.from_json)
        if self.config.variant != "online":
            raise InputError(path, "poseaug.config", "variant must be 'online' to stream frame by frame")
        self._shapes: dict[str, tuple[int, ...]] = meta.parsed("poseaug.state", lambda d: _check_state(d, self.config))
        self._names = list(self._shapes)
        _check_graph(path, self.session, self._shapes)
        self.float16_weights = meta.flag("poseaug.float16_weights")
        self.metadata = dict(meta.meta)
        self.path = path
        # Preallocated buffers bound once: the frame, the pose outputs and two state sets that
        # swap roles each frame (outputs of frame t are the inputs of frame t + 1), so a step
        # allocates nothing and converts nothing.
        self._x = np.zeros((1, INPUT_SIZE), dtype=np.float32)
        self._rot = np.zeros((1, 24, 3, 3), dtype=np.float32)
        self._contact = np.zeros((1, 2), dtype=np.float32)
        self._buffers = [{n: np.zeros(s, dtype=np.float32) for n, s in self._shapes.items()} for _ in range(2)]
        self._bindings = [self._bind(self._buffers[k], self._buffers[1 - k]) for k in range(2)]
        self._cur = 0
        self.reset()

    def _bind(self, inputs: dict[str, np.ndarray], outputs: dict[str, np.ndarray]):
        io = self.session.io_binding()

        def bind(fn, name: str, arr: np.ndarray) -> None:
            fn(name, "cpu", 0, np.float32, list(arr.shape), arr.ctypes.data)

        bind(io.bind_input, "imu", self._x)
        bind(io.bind_output, "local_rot", self._rot)
        bind(io.bind_output, "contact_prob", self._contact)
        for n in self._names:
            bind(io.bind_input, f"in.{n}", inputs[n])
            bind(io.bind_output, f"out.{n}", outputs[n])
        return io

    def reset(self) -> None:
        """Forget the stream: zero LSTM states, translation back to 0."""
        for arr in self._buffers[self._cur].values():
            arr.fill(0.0)

    @property
    def state(self) -> dict[str, np.ndarray]:
        """A copy of the current state (``set_state`` restores it)."""
        return {k: v.copy() for k, v in self._buffers[self._cur].items()}

    def set_state(self, state: dict[str, np.ndarray]) -> None:
        if set(state) != set(self._shapes):
            raise ValueError(f"state must have the entries {self._names}")
        for k, arr in self._buffers[self._cur].items():
            arr[...] = np.asarray(state[k], dtype=np.float32).reshape(arr.shape)

    def step(self, frame72: np.ndarray) -> StreamFrame:
        """One frame of TransPose input (72,) -> pose, translation and contact of that frame.

        A frame with NaN or Inf raises :class:`InputError` before it reaches the state (one bad
        frame would otherwise poison every later one)."""
        x = np.asarray(frame72, dtype=np.float32).reshape(1, INPUT_SIZE)
        if not np.isfinite(x).all():
            raise InputError(None, "imu", "frame contains NaN or Inf; the stream state is unchanged")
        self._x[...] = x
        self.session.run_with_iobinding(self._bindings[self._cur])
        self._cur = 1 - self._cur
        return StreamFrame(self._rot[0].copy(), self._buffers[self._cur]["trans"][0].copy(), self._contact[0].copy())

    def step_imu(self, ori: np.ndarray, acc_global_m_s2: np.ndarray) -> StreamFrame:
        """One frame of six sensors (our site order, root last): (6, 3, 3) sensor-to-global
        rotations and (6, 3) global free accelerations in m/s^2."""
        from poseaug_stream.imu.transpose_input import transpose_input

        return self.step(transpose_input(ori, acc_global_m_s2))
