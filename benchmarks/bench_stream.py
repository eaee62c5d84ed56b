"""Live path acceptance: a 60-s session at 60 Hz through the mock device, the pty and the pipeline.

The session (:func:`poseaug_stream.stream.mock.scenario.capture_session`): reference sensor held
on the body axes (7 s), T-pose (7 s), then generated ``mixed`` motion (46 s); random mounting
rotations, a z-up inertial frame at a random heading, realistic sensor noise. The mock device
runs in its own process at real time; the host calibrates with the guided flow and runs the
online TransPose (ONNX, one thread) frame by frame. Reported per run: latency (byte arrival to
pose out) p50/p99/max, the accounting (sent = received + dropped), the recovered mountings, and
the pose error live vs the same model offline on the same data with the true calibration.

Runs: ``python`` writer with the default scheduler and with ``--realtime`` (SCHED_FIFO for the
capture thread), and the C ``virtual_device`` as writer (accounting and latency). Writes
``benchmarks/results/stream.json`` (keeps the ``soak`` section of ``soak_stream.py``).

    .venv/bin/python benchmarks/bench_stream.py [--seconds 60] [--model models/transpose_online.onnx]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from poseaug_stream.utils.atomic import atomic_write_json, read_json_object  # noqa: E402
from poseaug_stream.utils.machine import cpu_model  # noqa: E402

RESULTS = REPO / "benchmarks" / "results" / "stream.json"
GOAL_P99_MS = 5.0


def machine_info() -> dict:
    model = cpu_model()
    import onnxruntime

    return {"cpu_model": model, "cores": os.cpu_count(), "python": platform.python_version(),
            "numpy": np.__version__, "onnxruntime": onnxruntime.__version__, "platform": platform.platform()}


def load_avg() -> list[float]:
    try:
        return [float(x) for x in Path("/proc/loadavg").read_text().split()[:3]]
    except OSError:
        return []


def estimator_for(model: str | None, tmp: Path):
    """The shipped model, or (said so in the results) a full-size TransPose with random weights:
    the same per-frame cost, meaningless poses."""
    from poseaug_stream.stream.inference import DEFAULT_MODEL, OnnxPoseEstimator

    path = Path(model) if model else DEFAULT_MODEL
    if path.is_file():
        return OnnxPoseEstimator(path), {"path": str(path), "weights": "trained"}
    import torch

    from poseaug_stream.mocap.model import TransPoseConfig, TransPoseNet
    from poseaug_stream.mocap.onnx_export import export_onnx

    torch.manual_seed(0)
    out = tmp / "transpose_random.onnx"
    export_onnx(TransPoseNet(TransPoseConfig()), out, parity_frames=30)
    return OnnxPoseEstimator(out), {"path": None, "weights": f"random (no {path} yet): latency only"}


def summarize(report: dict) -> dict:
    s = report["stream"]
    out = {"wall_s": round(report["wall_s"], 2), "scheduling": s["scheduling"], "writer": report["writer"],
           "frames": s["frames"], "dropped": s["dropped"], "crc_errors": s["crc_errors"], "reconnects": s["reconnects"],
           "rate_hz": s["rate_hz"], "latency_p50_ms": s["latency_p50_ms"], "latency_p99_ms": s["latency_p99_ms"],
           "latency_max_ms": s["latency_max_ms"], "accounting": report["accounting"],
           "p99_within_goal": (s["latency_p99_ms"] or 1e9) <= GOAL_P99_MS}
    if "calibration" in report:
        out["calibration"] = {k: report["calibration"][k] for k in ("max_mounting_error_deg", "mounting_error_deg",
                                                                     "r_gi_error_deg")}
    pose = report.get("pose")
    if pose and pose.get("mean"):
        out["pose_error"] = {**pose["mean"], "replay_max_abs_diff": pose["replay_max_abs_diff"],
                             "first_live_frame": pose["first_live_frame"]}
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="session length (preamble included)")
    ap.add_argument("--c-seconds", type=float, default=20.0, help="length of the C-writer run (0: skip)")
    ap.add_argument("--model", default=None)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--runs", default="default,realtime", help="python-writer runs: default and/or realtime")
    args = ap.parse_args()

    from poseaug_stream.data.procedural import generate_motion
    from poseaug_stream.stream.mock.harness import run_session
    from poseaug_stream.stream.mock.scenario import capture_session, inertial_frame, random_mounting

    rng = np.random.default_rng(args.seed)
    motion_s = max(1.0, args.seconds - 14.0)
    session = capture_session([generate_motion("mixed", seconds=motion_s, seed=args.seed)], random_mounting(args.seed),
                              inertial_frame(float(rng.uniform(0, 360)), "z"), seed=args.seed)
    results = {"machine": machine_info(), "date": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
               "session": {"frames": session.imu.num_frames, "seconds": session.imu.num_frames / session.imu.fps,
                           "rate_hz": session.imu.fps, "segments": session.segments}, "goal_p99_ms": GOAL_P99_MS}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        estimator, model_info = estimator_for(args.model, tmp)
        results["model"] = model_info
        for run in [r for r in args.runs.split(",") if r]:
            load = load_avg()
            print(f"[{run}] {session.imu.num_frames} frames at 60 Hz, load {load}", flush=True)
            rep = run_session(session, tmp / run, estimator, realtime=(run == "realtime"), record=True,
                              echo=lambda t, run=run: print(f"  [{run}] {t}", flush=True), name=run)
            results[f"acceptance_{run}"] = {**summarize(rep), "load_avg_before": load, "load_avg_after": load_avg()}
        if args.c_seconds > 0:
            from poseaug_stream.stream.mock import find_virtual_device

            if find_virtual_device() is None:
                results["c_writer"] = {"skipped": "virtual_device not built (make test-firmware)"}
            else:
                n = int(args.c_seconds * session.imu.fps)
                short = capture_session([generate_motion("mixed", seconds=max(1.0, args.c_seconds - 14.0),
                                                         seed=args.seed)], session.mounting, session.r_ig,
                                        seed=args.seed)
                load = load_avg()
                print(f"[c_writer] {short.imu.num_frames} frames via virtual_device", flush=True)
                rep = run_session(short, tmp / "c", estimator, writer="c", realtime=True, record=False, score=False,
                                  echo=lambda t: print(f"  [c] {t}", flush=True), name="c")
                results["c_writer"] = {**summarize(rep), "load_avg_before": load, "load_avg_after": load_avg(),
                                       "frames_requested": n}
    old = read_json_object(RESULTS)
    if "soak" in old:
        results["soak"] = old["soak"]
    atomic_write_json(RESULTS, results)
    print(json.dumps({k: v for k, v in results.items() if k != "session"}, indent=1, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
