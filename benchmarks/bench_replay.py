"""Offline replay throughput (issue 19): ``poseaug stream --replay FILE --speed 0`` with the ONNX model.

One run, interleaved repetitions (medians), the load before each:

- ``model_only``: the estimator stepped on the same frames' model inputs in a tight loop, the
  ceiling of a frame-by-frame replay (the online TransPose is recurrent: one frame per step);
- ``model_chunks``: the same inputs through the chunk companion (``step_many`` on chunks of
  ``OFFLINE_MODEL_BATCH`` frames), the ceiling of a chunked replay;
- ``pipeline``: :class:`~poseaug_stream.stream.pipeline.Pipeline` on a :class:`ReplaySource` at
  speed 0 (no sinks), in process, frame by frame (``model_batch`` 1, the live setting);
- ``pipeline_chunked``: the same with ``model_batch`` = ``OFFLINE_MODEL_BATCH`` (what
  ``poseaug stream --replay --speed 0`` runs);
- ``cli_quiet`` / ``cli_status`` / ``cli_record``: the command itself in a child process, its
  frames over the loop's wall time (``elapsed_s`` of ``--stats-json`` less the start-up before
  the first frame is not separable, so it is included), with ``--quiet``, with the status line,
  and with ``--record``.

``onnx_options``: the model alone with 1 intra-op thread (the default), 2 threads spinning and 2
threads not spinning (``session.intra_op.allow_spinning``), interleaved.

Writes ``benchmarks/results/replay.json``.

    .venv/bin/python benchmarks/bench_replay.py [--seconds 60] [--reps 3] [--model PATH]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from benchmarks.bench_stream import load_avg, machine_info  # noqa: E402
from poseaug_stream.utils.atomic import atomic_write_json  # noqa: E402

RESULTS = REPO / "benchmarks" / "results" / "replay.json"
GOAL_FRAMES_PER_S = 1500.0  # 25x real time at 60 Hz
#: model-only variants: name -> (intra-op threads, allow_spinning)
ONNX_OPTIONS = {"1thread": (1, False), "2threads_spin": (2, True), "2threads_nospin": (2, False)}


def _model_only(estimator, inputs: np.ndarray) -> float:
    estimator.reset()
    t0 = time.perf_counter()
    for x in inputs:
        estimator.step(x)
    return len(inputs) / (time.perf_counter() - t0)


def _model_chunks(estimator, inputs: np.ndarray, chunk: int) -> float:
    estimator.reset()
    t0 = time.perf_counter()
    for i in range(0, len(inputs), chunk):
        estimator.step_many(inputs[i:i + chunk])
    return len(inputs) / (time.perf_counter() - t0)


def _pipeline(path: Path, estimator, model_batch: int = 1) -> tuple[float, dict]:
    from poseaug_stream.stream.mock.files import load_replay
    from poseaug_stream.stream.pipeline import Pipeline, PipelineConfig
    from poseaug_stream.stream.sources import ReplaySource

    estimator.reset()
    batch = {"batch": model_batch} if model_batch > 1 else {}
    pipe = Pipeline(ReplaySource.from_imu(load_replay(path), speed=0, **batch), estimator,
                    config=PipelineConfig(model_batch=model_batch))
    t0 = time.perf_counter()
    pipe.run()
    fps = pipe.stats.frames / (time.perf_counter() - t0)
    return fps, pipe.stats_json()["latency_ms"]


def _cli(path: Path, model: str, tmp: Path, extra: list[str]) -> float:
    stats = tmp / "cli_stats.json"
    cmd = [sys.executable, "-m", "poseaug_stream.cli", "stream", "--replay", str(path), "--speed", "0", "--model",
           model, "--stats-json", str(stats), *extra]
    subprocess.run(cmd, check=True, cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    s = json.loads(stats.read_text())
    return s["frames"] / s["elapsed_s"]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="length of the replayed session at 60 Hz")
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--model", default=None, help="ONNX model (default: the shipped default model)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()

    from poseaug_stream.data.imu_sequence import save_imu
    from poseaug_stream.data.procedural import generate_motion
    from poseaug_stream.imu.transpose_input import imu_transpose_input
    from poseaug_stream.stream.inference import DEFAULT_MODEL, OnnxPoseEstimator
    from poseaug_stream.stream.mock.scenario import capture_session, inertial_frame, random_mounting
    from poseaug_stream.commands.stream import OFFLINE_MODEL_BATCH
    from poseaug_stream.stream.onnx_chunk import chunk_path
    from poseaug_stream.stream.onnx_runtime import OnnxPoseStreamer, load_model

    model = Path(args.model) if args.model else DEFAULT_MODEL
    session = capture_session([generate_motion("mixed", seconds=max(1.0, args.seconds - 14.0), seed=args.seed)],
                              random_mounting(args.seed), inertial_frame(20.0, "z"), seed=args.seed)
    estimator = OnnxPoseEstimator(model)
    inputs = imu_transpose_input(session.imu).astype(np.float32)
    results = {"machine": machine_info(), "date": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
               "command": f"python benchmarks/bench_replay.py --seconds {args.seconds:g} --reps {args.reps}",
               "model": str(model.relative_to(REPO) if model.is_relative_to(REPO) else model),
               "frames": session.imu.num_frames, "goal_frames_per_s": GOAL_FRAMES_PER_S,
               "chunk_model": chunk_path(model).name if chunk_path(model).is_file() else None,
               "model_batch": OFFLINE_MODEL_BATCH, "runs": []}
    variants = {"cli_quiet": ["--quiet"], "cli_status": [], "cli_record": ["--quiet", "--record"]}
    option_models: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        path = tmp / "session.npz"
        save_imu(path, session.imu)
        for rep in range(args.reps):
            run = {"rep": rep, "load_avg_before": load_avg(), "frames_per_s": {}}
            run["frames_per_s"]["model_only"] = round(_model_only(estimator, inputs), 1)
            run["frames_per_s"]["model_chunks"] = round(_model_chunks(estimator, inputs, OFFLINE_MODEL_BATCH), 1)
            fps, lat = _pipeline(path, estimator)
            run["frames_per_s"]["pipeline"] = round(fps, 1)
            run["frames_per_s"]["pipeline_chunked"] = round(_pipeline(path, estimator, OFFLINE_MODEL_BATCH)[0], 1)
            run["pipeline_stages_mean_ms"] = {k: v["mean_ms"] for k, v in lat.items() if k in ("calibrate", "infer",
                                                                                              "sinks")}
            for name, extra in variants.items():
                extra = [*extra, str(tmp / "rec.npz")] if name == "cli_record" else extra
                run["frames_per_s"][name] = round(_cli(path, str(model), tmp, extra), 1)
            for name, (threads, spin) in ONNX_OPTIONS.items():
                if name not in option_models:
                    option_models[name] = OnnxPoseStreamer(load_model(model, threads=threads, allow_spinning=spin))
                run["frames_per_s"][f"model_{name}"] = round(_model_only(option_models[name], inputs), 1)
            run["load_avg_after"] = load_avg()
            print(json.dumps(run), flush=True)
            results["runs"].append(run)
    names = list(results["runs"][0]["frames_per_s"])
    med = {n: round(float(np.median([r["frames_per_s"][n] for r in results["runs"]])), 1) for n in names}
    results["median_frames_per_s"] = med
    results["ratio_to_model_only"] = {n: round(med[n] / med["model_only"], 3) for n in names}
    results["goal_met"] = med["cli_quiet"] >= GOAL_FRAMES_PER_S
    loads = [r["load_avg_before"][0] for r in results["runs"] if r["load_avg_before"]]
    results["load_1min"] = [min(loads), max(loads)] if loads else None
    atomic_write_json(RESULTS, results)
    print(json.dumps({k: results[k] for k in ("median_frames_per_s", "ratio_to_model_only", "goal_met", "load_1min")},
                     indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
