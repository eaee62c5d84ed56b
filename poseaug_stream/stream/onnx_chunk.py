"""The online TransPose over a chunk of frames per call: offline replay at full speed, no torch.

A per-frame call of the streaming export (:mod:`.onnx_runtime`) pays onnxruntime's per-node
overhead (~190 small nodes) and reads every LSTM weight once per frame; a chunk of T frames
pays both once per chunk (the input products of every LSTM become one matrix product). A
replay at ``--speed 0`` knows its next frames, so it can run them as one chunk; a live stream
cannot and keeps the per-frame graph.

The chunk graph is the companion file ``<model>.chunk.onnx`` written by ``poseaug transpose
export-onnx --chunk``: the same weights, the same state layout as the per-frame file, so a
stream moves between the two between any two frames (:func:`run_chunk` reads and writes the
per-frame state dict in place). Graph inputs: ``imu`` (T, 72), ``in.h.<stage>`` /
``in.c.<stage>``, ``in.last_feet`` (1, 2, 3), ``in.started`` (1, 1); outputs: ``local_rot``
(T, 24, 3, 3), ``contact_prob`` (T, 2), ``feet`` (T, 2, 3) and ``vel`` (T, 3) (the fused
velocity in m/frame before the floor constraint) and ``out.h.*`` / ``out.c.*``. The floor
constraint makes the translation a scan over frames; it is done here (a few flops a frame),
exactly as :func:`poseaug_stream.mocap.model.floor_constrained`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from poseaug_stream.errors import InputError
from poseaug_stream.imu.transpose_input import INPUT_SIZE
from poseaug_stream.stream.onnx_runtime import session_options, state_shapes
from poseaug_stream.stream.transpose_config import STAGE_NAMES, TransPoseConfig
from poseaug_stream.utils.input_files import check_input_file
from poseaug_stream.utils.model_metadata import MetadataReader

CHUNK_FORMAT = "poseaug_stream.transpose_onnx_chunk"
COMPANION_TOLERANCE = 1e-4  # max abs difference of rotation-matrix entries, chunk vs per-frame file
_RNN = [f"{hc}.{s}" for s in STAGE_NAMES for hc in ("h", "c")]


def chunk_path(model_path: str | Path) -> Path:
    """Where the chunk companion of a per-frame export lives: ``x.onnx`` -> ``x.chunk.onnx``."""
    p = Path(model_path)
    return p.with_name(p.stem + ".chunk.onnx")


@dataclass(frozen=True)
class OnnxChunkModel:
    """A loaded chunk graph and what its metadata declares (immutable)."""

    path: Path
    session: Any
    config: TransPoseConfig
    floor_y: float  # metres: the feet's rest height relative to the root (TransPoseNet.floor_y)
    metadata: Mapping[str, str]

    def new_state(self) -> dict[str, np.ndarray]:
        """A zero stream state, the per-frame export's layout (``OnnxStreamState.current``)."""
        return {n: np.zeros(s, np.float32) for n, s in state_shapes(self.config).items()}


@dataclass
class ChunkFrames:
    """T output frames: local_rot (T, 24, 3, 3), trans (T, 3) metres, contact_prob (T, 2)."""

    local_rot: np.ndarray
    trans: np.ndarray
    contact_prob: np.ndarray


def load_chunk_model(path: str | Path, *, threads: int = 1) -> OnnxChunkModel:
    """Open a chunk graph; an unreadable file, another format or a graph without the expected
    inputs is an :class:`InputError` naming the file and field."""
    import onnxruntime as ort

    path = check_input_file(path, "chunk model file")
    try:
        session = ort.InferenceSession(str(path), session_options(threads), providers=["CPUExecutionProvider"])
    except Exception as exc:  # onnxruntime raises its own types for unreadable models
        raise InputError(path, None, f"not a loadable ONNX model ({str(exc).splitlines()[0][:200]})") from None
    meta = MetadataReader(path, session.get_modelmeta().custom_metadata_map, "ONNX metadata")
    meta.require("poseaug.format", CHUNK_FORMAT, hint=" (not a TransPose chunk graph)")
    config = meta.parsed("poseaug.config", TransPoseConfig.from_json)
    floor_y = meta.number("poseaug.floor_y", lo=-3.0, hi=3.0)  # metres: a body's foot height, not anything
    shapes = state_shapes(config)
    want_in = {"imu": 2, **{f"in.{n}": len(shapes[n]) for n in _RNN}, "in.last_feet": 3, "in.started": 2}
    want_out = {"local_rot": 4, "contact_prob": 2, "feet": 3, "vel": 2, **{f"out.{n}": len(shapes[n]) for n in _RNN}}
    for kind, got, want in (("input", session.get_inputs(), want_in), ("output", session.get_outputs(), want_out)):
        have = {a.name: a for a in got}
        for name, rank in want.items():
            if name not in have or len(have[name].shape) != rank or have[name].type != "tensor(float)":
                raise InputError(path, "graph", f"has no float {kind} {name!r} of rank {rank} (not a chunk export)")
    return OnnxChunkModel(path, session, config, float(floor_y), dict(meta.meta))


def run_chunk(model: OnnxChunkModel, state: dict[str, np.ndarray], frames72: np.ndarray) -> ChunkFrames:
    """T frames of TransPose input (T, 72) -> their T output frames; ``state`` (the per-frame
    layout) is advanced in place past the last frame. A chunk with NaN or Inf raises
    :class:`InputError` before anything changes."""
    x = np.ascontiguousarray(frames72, dtype=np.float32)
    if x.ndim != 2 or x.shape[1] != INPUT_SIZE or len(x) == 0:
        raise ValueError(f"frames must be (T >= 1, {INPUT_SIZE}), got {x.shape}")
    if not np.isfinite(x).all():
        raise InputError(None, "imu", "chunk contains NaN or Inf; the stream state is unchanged")
    feeds = {"imu": x, "in.last_feet": state["last_feet"], "in.started": state["started"],
             **{f"in.{n}": state[n] for n in _RNN}}
    local_rot, contact, feet, vel, *rnn = model.session.run(None, feeds)
    trans = floor_scan(state["trans"][0], feet, vel, model.floor_y)
    for n, v in zip(_RNN, rnn):
        state[n][...] = v
    state["last_feet"][...] = feet[-1:]
    state["trans"][...] = trans[-1:]
    state["started"][...] = 1.0
    return ChunkFrames(local_rot, trans, contact)


def floor_scan(trans0_m: np.ndarray, feet_m: np.ndarray, vel_m: np.ndarray, floor_y_m: float) -> np.ndarray:
    """(3,) translation before the chunk, (T, 2, 3) feet relative to the root, (T, 3) fused
    velocity (m/frame) -> (T, 3) translation: each step's Y raised so the lower foot ends on
    or above the floor (:func:`poseaug_stream.mocap.model.floor_constrained`), in float32 as the
    per-frame graph computes it."""
    lowest = feet_m[:, :, 1].min(axis=1)
    out = np.empty(vel_m.shape, np.float32)
    cur = np.asarray(trans0_m, np.float32).copy()
    floor = np.float32(floor_y_m)
    for t in range(len(vel_m)):  # a scan: each step depends on the translation so far
        foot_y = cur[1] + lowest[t]
        vy = vel_m[t, 1]
        cur[0] += vel_m[t, 0]
        cur[1] += floor - foot_y if foot_y + vy <= floor else vy
        cur[2] += vel_m[t, 2]
        out[t] = cur
    return out


def companion_problem(chunk: OnnxChunkModel, step_model, frames: int = 8) -> str | None:
    """Why ``chunk`` is not the companion of the per-frame ``step_model`` (an
    :class:`~poseaug_stream.stream.onnx_runtime.OnnxPoseModel`), or None: another config, or
    other poses on a few frames of a plausible stream from a zero state (stale weights)."""
    from poseaug_stream.imu.transpose_input import plausible_transpose_input
    from poseaug_stream.stream.onnx_runtime import new_state, step

    if chunk.config != step_model.config:
        return "its config differs from the model's"
    x = plausible_transpose_input(frames, seed=0)
    per_frame = new_state(step_model)
    want = np.stack([step(step_model, per_frame, f)[0].local_rot for f in x])
    got = run_chunk(chunk, chunk.new_state(), x).local_rot
    diff = float(np.abs(want - got).max())
    return None if diff <= COMPANION_TOLERANCE else f"its poses differ from the model's by {diff:.2g} (other weights)"
