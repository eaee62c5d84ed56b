"""The exported online TransPose run frame by frame with onnxruntime: no torch needed.

Model apart from state (as :func:`poseaug_stream.mocap.model.step` on the torch side): an
:class:`OnnxPoseModel` is the loaded session and what its metadata says (config, state layout),
never changed after loading; an :class:`OnnxStreamState` is one stream's LSTM states,
translation and buffers; :func:`step` ``(model, state, frame72) -> (StreamFrame, state)`` runs
one frame. Two streams share one loaded model by holding one state each.
:class:`OnnxPoseStreamer` is the one-stream wrapper (``step(frame)``, ``reset()``).

The graph's inputs, outputs and ``poseaug.*`` metadata keys are written by
:func:`poseaug_stream.mocap.onnx_export.export_onnx` (its module docstring has the table).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from poseaug_stream.errors import InputError
from poseaug_stream.imu.transpose_input import INPUT_SIZE
from poseaug_stream.stream.transpose_config import STAGE_NAMES, STAGES, TransPoseConfig
from poseaug_stream.utils.input_files import check_input_file
from poseaug_stream.utils.model_metadata import MetadataReader

ONNX_FORMAT = "poseaug_stream.transpose_onnx"


def state_names(config: TransPoseConfig) -> list[str]:
    """State entries in graph order (without the ``in.``/``out.`` prefix)."""
    return [f"{hc}.{s}" for s in STAGE_NAMES for hc in ("h", "c")] + ["last_feet", "trans", "started"]


def state_shapes(config: TransPoseConfig) -> dict[str, tuple[int, ...]]:
    """The stream state's entries and shapes (batch of one) that ``config`` implies."""
    out: dict[str, tuple[int, ...]] = {}
    for spec, h in zip(STAGES, config.hidden):
        for hc in ("h", "c"):
            out[f"{hc}.{spec.name}"] = (config.num_layers, 1, h)
    return {**out, "last_feet": (1, 2, 3), "trans": (1, 3), "started": (1, 1)}


def session_options(threads: int = 1, allow_spinning: bool = False):
    """onnxruntime options for low, steady per-frame latency: one intra-op thread (no thread
    pool hand-offs), sequential execution, all graph optimisations (the float16 casts fold away).

    ``allow_spinning``: with ``threads`` > 1, let pool threads spin between frames. Off: on two
    shared cores a spinning pool competes with the loop itself (measured in
    ``benchmarks/bench_replay.py``: 2 threads spinning were slower than 2 threads not spinning,
    and both slower than 1 thread, which has no pool to spin)."""
    import onnxruntime as ort

    so = ort.SessionOptions()
    so.add_session_config_entry("session.intra_op.allow_spinning", "1" if allow_spinning else "0")
    so.intra_op_num_threads = int(threads)
    so.inter_op_num_threads = 1
    so.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    so.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    so.log_severity_level = 3
    return so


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


@dataclass(frozen=True)
class OnnxPoseModel:
    """A loaded streaming export: the onnxruntime session and what its metadata declares.
    Immutable; every stream's state lives in its own :class:`OnnxStreamState`."""

    path: Path
    session: Any  # onnxruntime.InferenceSession, shared by every state made from this model
    config: TransPoseConfig
    shapes: Mapping[str, tuple[int, ...]]  # state entry -> shape, graph order
    float16_weights: bool
    metadata: Mapping[str, str] = field(repr=False)


def load_model(model_path: str | Path, *, threads: int = 1, allow_spinning: bool = False) -> OnnxPoseModel:
    """Open an exported online TransPose; an unreadable file, a foreign graph or metadata that
    does not match the graph is an :class:`InputError` naming the file and field."""
    import onnxruntime as ort

    path = check_input_file(model_path, "model file")
    try:
        session = ort.InferenceSession(str(path), session_options(threads, allow_spinning), providers=["CPUExecutionProvider"])
    except Exception as exc:  # onnxruntime raises its own types for unreadable models
        raise InputError(path, None, f"not a loadable ONNX model ({str(exc).splitlines()[0][:200]})") from None
    meta = MetadataReader(path, session.get_modelmeta().custom_metadata_map, "ONNX metadata")
    meta.require("poseaug.format", ONNX_FORMAT, hint=" (not a TransPose streaming model)")
    config = meta.parsed("poseaug.config", TransPoseConfig.from_json)
    if config.variant != "online":
        raise InputError(path, "poseaug.config", "variant must be 'online' to stream frame by frame")
    shapes = meta.parsed("poseaug.state", lambda d: _check_state(d, config))
    _check_graph(path, session, shapes)
    return OnnxPoseModel(path, session, config, dict(shapes), meta.flag("poseaug.float16_weights"), dict(meta.meta))


class OnnxStreamState:
    """One stream's state for one :class:`OnnxPoseModel`: preallocated buffers bound to the
    session once (the frame, the pose outputs and two state sets that swap roles each frame:
    outputs of frame t are the inputs of frame t + 1), so a step allocates nothing."""

    def __init__(self, model: OnnxPoseModel):
        self.session = model.session  # the bindings below belong to this session only
        self.x = np.zeros((1, INPUT_SIZE), dtype=np.float32)
        self.rot = np.zeros((1, 24, 3, 3), dtype=np.float32)
        self.contact = np.zeros((1, 2), dtype=np.float32)
        self.buffers = [{n: np.zeros(s, dtype=np.float32) for n, s in model.shapes.items()} for _ in range(2)]
        self.bindings = [self._bind(self.buffers[k], self.buffers[1 - k]) for k in range(2)]
        self.cur = 0

    def _bind(self, inputs: dict[str, np.ndarray], outputs: dict[str, np.ndarray]):
        io = self.session.io_binding()

        def bind(fn, name: str, arr: np.ndarray) -> None:
            fn(name, "cpu", 0, np.float32, list(arr.shape), arr.ctypes.data)

        bind(io.bind_input, "imu", self.x)
        bind(io.bind_output, "local_rot", self.rot)
        bind(io.bind_output, "contact_prob", self.contact)
        for n in inputs:
            bind(io.bind_input, f"in.{n}", inputs[n])
            bind(io.bind_output, f"out.{n}", outputs[n])
        return io

    @property
    def current(self) -> dict[str, np.ndarray]:
        """The buffers holding the state the next frame reads (live views, not copies)."""
        return self.buffers[self.cur]

    def reset(self) -> None:
        """Forget the stream: zero LSTM states, translation back to 0."""
        for arr in self.current.values():
            arr.fill(0.0)

    def snapshot(self) -> dict[str, np.ndarray]:
        """A copy of the current state (``restore`` puts it back)."""
        return {k: v.copy() for k, v in self.current.items()}

    def restore(self, values: Mapping[str, np.ndarray]) -> None:
        if set(values) != set(self.current):
            raise ValueError(f"state must have the entries {list(self.current)}")
        for k, arr in self.current.items():
            arr[...] = np.asarray(values[k], dtype=np.float32).reshape(arr.shape)


def new_state(model: OnnxPoseModel) -> OnnxStreamState:
    """A fresh stream (zero state) for ``model``."""
    return OnnxStreamState(model)


def step(model: OnnxPoseModel, state: OnnxStreamState, frame72: np.ndarray) -> tuple[StreamFrame, OnnxStreamState]:
    """One frame of TransPose input (72,) -> (pose, translation and contact of that frame, the
    state advanced; the same object, updated in place).

    A frame with NaN or Inf raises :class:`InputError` before it reaches the state (one bad
    frame would otherwise poison every later one)."""
    if state.session is not model.session:
        raise ValueError(f"this stream state was made for another model than {model.path.name}")
    x = np.asarray(frame72, dtype=np.float32).reshape(1, INPUT_SIZE)
    if not np.isfinite(x).all():
        raise InputError(None, "imu", "frame contains NaN or Inf; the stream state is unchanged")
    state.x[...] = x
    model.session.run_with_iobinding(state.bindings[state.cur])
    state.cur = 1 - state.cur
    return StreamFrame(state.rot[0].copy(), state.current["trans"][0].copy(), state.contact[0].copy()), state


class OnnxPoseStreamer:
    """One stream over one model: :func:`step` with the state kept between calls.

    >>> streamer = OnnxPoseStreamer("models/transpose_online.onnx")
    >>> frame = streamer.step(imu72)               # (72,) TransPose input of one frame, 60 Hz
    >>> frame.local_rot, frame.trans               # (24, 3, 3), (3,)
    >>> streamer.reset()                           # a new stream (e.g. after recalibration)
    """

    def __init__(self, model_path: str | Path | OnnxPoseModel, *, threads: int = 1):
        self.model = model_path if isinstance(model_path, OnnxPoseModel) else load_model(model_path, threads=threads)
        self._state = new_state(self.model)

    # what the model declares, as attributes of the streamer (callers read them here)
    session = property(lambda self: self.model.session)
    config = property(lambda self: self.model.config)
    path = property(lambda self: self.model.path)
    float16_weights = property(lambda self: self.model.float16_weights)
    metadata = property(lambda self: dict(self.model.metadata))

    def reset(self) -> None:
        """Forget the stream: zero LSTM states, translation back to 0."""
        self._state.reset()

    @property
    def live_state(self) -> dict[str, np.ndarray]:
        """The buffers the next :meth:`step` reads (live views: a chunk runner advances them
        in place, :func:`poseaug_stream.stream.onnx_chunk.run_chunk`)."""
        return self._state.current

    @property
    def state(self) -> dict[str, np.ndarray]:
        """A copy of the current state (``set_state`` restores it)."""
        return self._state.snapshot()

    def set_state(self, state: dict[str, np.ndarray]) -> None:
        self._state.restore(state)

    def step(self, frame72: np.ndarray) -> StreamFrame:
        """One frame of TransPose input (72,) -> pose, translation and contact of that frame
        (see :func:`step`)."""
        out, self._state = step(self.model, self._state, frame72)
        return out

    def step_imu(self, ori: np.ndarray, acc_global_m_s2: np.ndarray) -> StreamFrame:
        """One frame of six sensors (our site order, root last): (6, 3, 3) sensor-to-global
        rotations and (6, 3) global free accelerations in m/s^2."""
        from poseaug_stream.imu.transpose_input import transpose_input

        return self.step(transpose_input(ori, acc_global_m_s2))
