"""Per-frame latency of the streaming model: onnxruntime (:class:`OnnxPoseStreamer`) vs torch
(:func:`poseaug_stream.mocap.model.step`), one thread each, in the same process, back to back.

Each call is timed with ``perf_counter_ns`` around one frame (input conversion and state
bookkeeping included, as a live loop pays them); the first ``warmup`` frames are not counted.
The input is a plausible six-sensor stream (:func:`~poseaug_stream.mocap.onnx_export.plausible_imu`);
latency does not depend on the values. Without a checkpoint the torch side is an untrained
network of the ONNX model's architecture (speed does not depend on the weights).
"""

from __future__ import annotations

import os
import platform
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from poseaug_stream.errors import InputError
from poseaug_stream.utils.input_files import check_input_file
from poseaug_stream.utils.machine import cpu_model


def machine_info(threads: int) -> dict[str, Any]:
    import onnxruntime
    import torch

    cpu = cpu_model()
    return {"cpu": cpu, "cores": os.cpu_count(), "threads": threads, "torch": torch.__version__,
            "onnxruntime": onnxruntime.__version__, "python": sys.version.split()[0], "platform": platform.platform(),
            "load_avg_1min": os.getloadavg()[0] if hasattr(os, "getloadavg") else None}


def _stats(ns: list[int]) -> dict[str, float]:
    ms = np.asarray(ns, dtype=np.float64) / 1e6
    return {"p50_ms": float(np.percentile(ms, 50)), "p99_ms": float(np.percentile(ms, 99)),
            "mean_ms": float(ms.mean()), "max_ms": float(ms.max())}


def bench_streaming(model_path: str | Path, *, ckpt: str | Path | None = None, frames: int = 3000,
                    warmup: int = 200, threads: int = 1) -> dict[str, Any]:
    """ONNX and torch per-frame latency -> ``{"p50_ms", "p99_ms", "torch_p50_ms", ...}``."""
    import torch

    from poseaug_stream.mocap.model import TransPoseNet, initial_state, load_model, step
    from poseaug_stream.mocap.onnx_export import OnnxPoseStreamer, check_parity, float16_rounded, plausible_imu

    for name, value, low in (("frames", frames, 1), ("warmup", warmup, 0), ("threads", threads, 1)):
        if int(value) != value or value < low:
            raise InputError(None, name, f"must be an integer >= {low}, got {value}")
    check_input_file(model_path, "ONNX model file")
    streamer = OnnxPoseStreamer(model_path, threads=threads)
    if ckpt is not None:
        net, _ = load_model(ckpt)
        if streamer.float16_weights:  # the file holds the float16-rounded weights: compare with those
            net = float16_rounded(net)
    else:
        net = TransPoseNet(streamer.config).eval()
    imu = plausible_imu(frames + warmup)
    onnx_ns = []
    for i, frame in enumerate(imu):
        t = time.perf_counter_ns()
        streamer.step(frame)
        if i >= warmup:
            onnx_ns.append(time.perf_counter_ns() - t)
    old_threads = torch.get_num_threads()
    torch.set_num_threads(threads)
    torch_ns = []
    try:
        with torch.inference_mode():
            state = initial_state(net)
            for i, frame in enumerate(imu):
                t = time.perf_counter_ns()
                out, state = step(net, state, torch.from_numpy(frame).unsqueeze(0))
                out.local_rot.numpy()
                if i >= warmup:
                    torch_ns.append(time.perf_counter_ns() - t)
    finally:
        torch.set_num_threads(old_threads)
    o, tt = _stats(onnx_ns), _stats(torch_ns)
    result: dict[str, Any] = {
        **o, "torch_p50_ms": tt["p50_ms"], "torch_p99_ms": tt["p99_ms"], "torch_mean_ms": tt["mean_ms"],
        "speedup_p50": tt["p50_ms"] / o["p50_ms"], "frames": frames, "warmup": warmup,
        "model": str(model_path), "model_bytes": Path(model_path).stat().st_size, "machine": machine_info(threads),
    }
    if ckpt is not None:
        rot, tr = check_parity(net, model_path, imu[: min(len(imu), 600)])
        result["parity_rot_max_abs"], result["parity_trans_max_abs"] = rot, tr
    return result
