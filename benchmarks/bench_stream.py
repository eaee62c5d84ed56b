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

``--latency`` (issue 19) instead measures the goal setting: default scheduler, recorder and VMC
(to a local UDP port) on, the per-stage breakdown of every run, today's sinks on the loop's
thread against the sinks' writer thread (and that with ``--realtime``, for reference), interleaved
in one run (A B C A B C ...) with the load before and after each, into
``benchmarks/results/stream_latency.json``.

    .venv/bin/python benchmarks/bench_stream.py [--seconds 60] [--model models/transpose_online.onnx]
    .venv/bin/python benchmarks/bench_stream.py --latency [--seconds 40] [--reps 2]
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
LATENCY_RESULTS = REPO / "benchmarks" / "results" / "stream_latency.json"
GOAL_P99_MS = 5.0
#: issue 19: byte arrival to pose out at 60 Hz, default scheduler, recorder and VMC on
LATENCY_GOAL_MS = {"p50": 1.0, "p99": 3.0}
#: the variants of ``--latency``: name -> PipelineConfig overrides
LATENCY_VARIANTS = {"sinks_inline": {"sink_thread": False}, "sinks_thread": {"sink_thread": True},
                    "sinks_thread_realtime": {"sink_thread": True, "realtime": True},
                    "sinks_thread_int8": {"sink_thread": True}}
#: variants run with another model than ``--model``: name -> the shipped file (models/), skipped
#: with a note when it is not there
VARIANT_MODELS = {"sinks_thread_int8": "transpose_online_captured_int8.onnx"}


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


class _UdpDrain:
    """A local UDP port the VMC sink sends to, read on a thread so no datagram is refused."""

    def __init__(self) -> None:
        import socket
        import threading

        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.2)
        self.port = self.sock.getsockname()[1]
        self.datagrams = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                self.sock.recv(65536)
                self.datagrams += 1
            except TimeoutError:
                continue

    def close(self) -> int:
        self._stop.set()
        self._thread.join()
        self.sock.close()
        return self.datagrams


def _latency_run(session, out_dir: Path, estimator, variant: str) -> dict:
    from dataclasses import replace

    from poseaug_stream.stream.mock.harness import run_session
    from poseaug_stream.stream.sinks import VmcSink

    drain = _UdpDrain()
    overrides = LATENCY_VARIANTS[variant]

    def configure(pipeline) -> None:
        pipeline.config = replace(pipeline.config, **overrides)

    load = load_avg()
    try:
        rep = run_session(session, out_dir, estimator, record=True, sinks=[VmcSink("127.0.0.1", drain.port)],
                          status_every_s=0, score=False, collect=False, name=variant, on_running=configure)
    finally:
        received = drain.close()
    s = rep["stream"]
    return {"variant": variant, "config": overrides, "load_avg_before": load, "load_avg_after": load_avg(),
            "frames": s["frames"], "dropped": s["dropped"], "poses": s["poses"], "vmc_datagrams_received": received,
            "latency_ms": s["latency_ms"], "sink_thread": s["sink_thread"], "sink_errors": s["sink_errors"],
            "scheduling": s["scheduling"],
            "accounting": rep["accounting"]}


def _median(values: list) -> float | None:
    vals = [v for v in values if v is not None]
    return round(float(np.median(vals)), 4) if vals else None


def latency_main(args) -> int:
    """``--latency``: the goal setting, every variant interleaved in one run (module docstring)."""
    from poseaug_stream.data.procedural import generate_motion
    from poseaug_stream.stream.latency import STAGES
    from poseaug_stream.stream.mock.scenario import capture_session, inertial_frame, random_mounting

    rng = np.random.default_rng(args.seed)
    session = capture_session([generate_motion("mixed", seconds=max(1.0, args.seconds - 14.0), seed=args.seed)],
                              random_mounting(args.seed), inertial_frame(float(rng.uniform(0, 360)), "z"),
                              seed=args.seed)
    variants = [v for v in args.variants.split(",") if v]
    results = {"machine": machine_info(), "date": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
               "command": "python benchmarks/bench_stream.py --latency " + " ".join(
                   f"--{k} {getattr(args, k)}" for k in ("seconds", "reps")),
               "setting": "60 Hz, default scheduler, mock device (Python) on a pty, recorder and VMC (local UDP) on; "
                          "latency over the frames after the guided calibration",
               "session": {"frames": session.imu.num_frames, "rate_hz": session.imu.fps}, "goal_ms": LATENCY_GOAL_MS,
               "variants": {v: LATENCY_VARIANTS[v] for v in variants}, "runs": []}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        estimator, model_info = estimator_for(args.model, tmp)
        results["model"] = model_info
        estimators = {v: estimator for v in variants}
        for v in [v for v in variants if v in VARIANT_MODELS]:
            path = REPO / "models" / VARIANT_MODELS[v]
            if not path.is_file():
                print(f"skipping {v}: {path} is missing", flush=True)
                variants.remove(v)
                results["variants"].pop(v)
                continue
            estimators[v] = estimator_for(str(path), tmp)[0]
            results["variants"][v] = {**LATENCY_VARIANTS[v], "model": f"models/{path.name}"}
        for rep in range(args.reps):
            for v in variants:
                print(f"[{v} {rep + 1}/{args.reps}] load {load_avg()}", flush=True)
                r = _latency_run(session, tmp / f"{v}{rep}", estimators[v], v)
                r["rep"] = rep
                t = r["latency_ms"]["total"]
                print(f"  total p50 {t['p50_ms']} p99 {t['p99_ms']} max {t['max_ms']} ms; "
                      + ", ".join(f"{k} p50 {r['latency_ms'][k]['p50_ms']}" for k in STAGES), flush=True)
                results["runs"].append(r)
    summary = {}
    for v in variants:
        runs = [r for r in results["runs"] if r["variant"] == v]
        summary[v] = {k: {q: _median([r["latency_ms"][k][q] for r in runs]) for q in ("p50_ms", "p99_ms", "max_ms",
                                                                                    "mean_ms")}
                      for k in ("total", *STAGES)}
        done = [r["sink_thread"]["done_ms"] for r in runs if r["sink_thread"]]
        if done:
            summary[v]["sinks_written"] = {q: _median([d[q] for d in done]) for q in ("p50_ms", "p99_ms", "max_ms")}
        loads = [r["load_avg_before"][0] for r in runs if r["load_avg_before"]]
        summary[v]["load_1min"] = [min(loads), max(loads)] if loads else None
        t = summary[v]["total"]
        summary[v]["goal_met"] = (t["p50_ms"] or 1e9) <= LATENCY_GOAL_MS["p50"] and (
            t["p99_ms"] or 1e9) <= LATENCY_GOAL_MS["p99"]
    if "sinks_inline" in summary and "sinks_thread" in summary:
        a, b = summary["sinks_inline"]["total"], summary["sinks_thread"]["total"]
        results["thread_vs_inline"] = {q: round(b[q] / a[q], 3) if a[q] and b[q] else None
                                       for q in ("p50_ms", "p99_ms", "max_ms", "mean_ms")}
    results["summary"] = summary
    atomic_write_json(LATENCY_RESULTS, results)
    print(json.dumps({"summary": summary, "thread_vs_inline": results.get("thread_vs_inline")}, indent=1))
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="session length (preamble included)")
    ap.add_argument("--c-seconds", type=float, default=20.0, help="length of the C-writer run (0: skip)")
    ap.add_argument("--model", default=None)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--runs", default="default,realtime", help="python-writer runs: default and/or realtime")
    ap.add_argument("--latency", action="store_true", help="the issue-19 goal setting instead (stream_latency.json)")
    ap.add_argument("--reps", type=int, default=2, help="--latency: repetitions of each variant, interleaved")
    ap.add_argument("--variants", default=",".join(LATENCY_VARIANTS), help="--latency: variants to run")
    args = ap.parse_args()
    if args.latency:
        return latency_main(args)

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
