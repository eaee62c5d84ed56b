"""Augmentation (stage 1 + stage 2) scaled out through Ray: 1 worker against 2, in one run.

Usage::

    .venv/bin/python benchmarks/bench_scaleout.py --data DATASET_DIR [--prior models/motion_prior_bandai_ds2.pt]
        [--split train] [--clips 60] [--times 4] [--max-rows 128] [--pairs 2] [--out benchmarks/results/scaleout.json]

The committed result used the Bandai Namco dataset-2 corpus built with ``poseaug dataset build``
(its reserved takes excluded by the build) and the shipped prior. The subset is ``--clips`` clips
taken evenly spaced over the split's sorted list, so every motion type is in it.

One local Ray instance (``num_cpus=2``) is started once and kept for every run, so its start-up
is not timed; each run creates its actors (the model put in the object store once) and is timed
from the first read to the last copy written, into a fresh folder. Runs are interleaved
(1, 2, 1, 2 workers ...) so that the load of a shared machine hits both alike; the 1-minute load
average is recorded before and after each. The copies of the 1- and 2-worker runs are compared
(0.0 = bitwise the same files). The ratio is median 1-worker wall time / median 2-worker wall time;
on a machine whose two cores are shared with other work it is pessimistic (the second worker
competes for a core the first one does not need), all the more as Ray runs its workers at nice 15
by default (recorded in the result), below any un-niced process.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import platform
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from poseaug_stream.augment.files import SourceClip, augment_clips  # noqa: E402
from poseaug_stream.augment.generate import GenerationConfig, window_bounds  # noqa: E402
from poseaug_stream.augment.physics.config import PhysicsConfig  # noqa: E402
from poseaug_stream.augment.vae import load_vae  # noqa: E402
from poseaug_stream.data.dataset import load_dataset  # noqa: E402
from poseaug_stream.data.motion import load_motion  # noqa: E402
from poseaug_stream.utils.atomic import atomic_write_json  # noqa: E402
from poseaug_stream.utils.machine import LoadRecord, cpu_model, judge_goal, load_average_1m, usable_cores  # noqa: E402

SHIPPED_PRIOR = ROOT / "models" / "motion_prior_bandai_ds2.pt"
GOAL_RATIO = 1.8


def subset(data: Path, split: str, count: int) -> list[SourceClip]:
    files = sorted(load_dataset(data).files(split))
    if not files:
        raise SystemExit(f"{data}: no clips in split {split!r}")
    idx = np.linspace(0, len(files) - 1, min(count, len(files))).round().astype(int)
    return [SourceClip(Path(files[i]), split) for i in dict.fromkeys(idx.tolist())]


def max_file_diff(a: Path, b: Path) -> float:
    """Largest absolute difference over every array of every file (inf if the file sets differ)."""
    na, nb = sorted(p.name for p in a.glob("*.npz")), sorted(p.name for p in b.glob("*.npz"))
    if na != nb:
        return float("inf")
    worst = 0.0
    for name in na:
        with np.load(a / name) as x, np.load(b / name) as y:
            if sorted(x.files) != sorted(y.files):
                return float("inf")
            for k in x.files:
                if x[k].dtype.kind == "f":
                    worst = max(worst, float(np.abs(x[k] - y[k]).max(initial=0.0)))
                elif not np.array_equal(x[k], y[k]):
                    return float("inf")
    return worst


def _niceness() -> int:
    return os.nice(0)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--data", required=True, type=Path, help="dataset folder from 'poseaug dataset build'")
    p.add_argument("--prior", type=Path, default=SHIPPED_PRIOR, help="motion prior (vae.pt)")
    p.add_argument("--split", default="train")
    p.add_argument("--clips", type=int, default=60, help="clips in the subset (sized for ~2-3 min at 1 worker)")
    p.add_argument("--times", type=int, default=4)
    p.add_argument("--max-rows", type=int, default=128,
                   help="decoder rows per generation group = per shard (smaller: more shards to balance)")
    p.add_argument("--pairs", type=int, default=2, help="(1 worker, 2 workers) pairs, interleaved")
    p.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "scaleout.json")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.WARNING)

    import ray

    torch.set_num_threads(1)
    vae = load_vae(args.prior)
    clips = subset(args.data, args.split, args.clips)
    frames = [load_motion(c.path).num_frames for c in clips]
    config = GenerationConfig(times=args.times, max_rows=args.max_rows, seed=0,
                              latent_scale=vae.recommended_latent_scale(1.5))
    windows = sum(len(window_bounds(f, config.window)) for f in frames)
    physics = PhysicsConfig()
    work = Path(tempfile.mkdtemp(prefix="bench_scaleout_"))
    runs = []
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        for rep in range(args.pairs):
            for workers in (1, 2):
                out = work / f"w{workers}_r{rep}"
                load_before = load_average_1m()
                t0 = time.perf_counter()
                report = augment_clips(vae.model, vae.fps, clips, out, config, progress=False, executor="ray",
                                       workers=workers, physics=physics)
                wall = time.perf_counter() - t0
                run = {"workers": workers, "repeat": rep, "wall_s": round(wall, 2),
                       "load_average_1m_before": load_before, "load_average_1m_after": load_average_1m(),
                       "failed": len(report.failed), "physics_failed": len(report.physics.failed),
                       "output_frames_per_s": round(report.generated_frames / wall, 1)}
                runs.append(run)
                print(json.dumps(run), flush=True)
        worker_niceness = ray.get(ray.remote(num_cpus=1)(_niceness).remote())
    finally:
        ray.shutdown()
    diff = max_file_diff(work / "w1_r0", work / "w2_r0")
    shutil.rmtree(work, ignore_errors=True)
    one = statistics.median(r["wall_s"] for r in runs if r["workers"] == 1)
    two = statistics.median(r["wall_s"] for r in runs if r["workers"] == 2)
    ratio = one / two
    loads = [r[k] for r in runs for k in ("load_average_1m_before", "load_average_1m_after") if r[k] is not None]
    result = {
        "command": "python benchmarks/bench_scaleout.py --data BANDAI_DS2_DATASET " + " ".join(
            f"--{k.replace('_', '-')} {v}" for k, v in (("split", args.split), ("clips", args.clips),
                                                        ("times", args.times), ("max_rows", args.max_rows),
                                                        ("pairs", args.pairs))),
        "prior": str(args.prior.resolve().relative_to(ROOT)) if args.prior.resolve().is_relative_to(ROOT)
        else args.prior.name,
        "corpus": {"dataset": args.data.name, "split": args.split, "clips": len(clips), "frames": sum(frames),
                   "minutes": round(sum(frames) / vae.fps / 60, 2), "fps": vae.fps, "windows": windows,
                   "output_frames": sum(frames) * args.times},
        "settings": {"times": args.times, "candidates": config.candidates, "window": config.window,
                     "max_rows": args.max_rows, "seed": config.seed, "latent_scale": config.latent_scale,
                     "physics_qp_solver": physics.qp_solver, "executor": "ray", "torch_threads_per_worker": 1,
                     "ray_worker_niceness": worker_niceness},
        "runs": runs,
        "median_wall_s": {"1": one, "2": two},
        "ratio": round(ratio, 3),
        "pair_ratios": [round(a["wall_s"] / b["wall_s"], 3) for a, b in zip(runs[::2], runs[1::2])],
        "max_abs_diff_1_vs_2_workers": diff,
        # the other work's load is the one before the first run (later ones include our own workers)
        "goal": judge_goal({"ratio_at_least": GOAL_RATIO, "met": ratio >= GOAL_RATIO},
                           LoadRecord(runs[0]["load_average_1m_before"], usable_cores(), None)),
        "load_average_1m_range": [min(loads), max(loads)] if loads else None,
        "note": ("ratio = median 1-worker wall / median 2-worker wall, interleaved runs; Ray runs its workers at "
                 f"nice {worker_niceness} (its default, RAY_worker_niceness), so on a shared machine the second "
                 "worker competes for a core below every un-niced process"),
        "machine": {"cpu": cpu_model(), "cores": os.cpu_count(), "usable_cores": usable_cores(),
                    "python": sys.version.split()[0], "torch": torch.__version__, "ray": ray.__version__,
                    "platform": platform.platform()},
    }
    atomic_write_json(args.out, result)
    print(f"{len(clips)} clips ({sum(frames)} frames, {result['corpus']['minutes']} min) x{args.times}: "
          f"1 worker {one:.1f} s, 2 workers {two:.1f} s, ratio {ratio:.2f} (goal {GOAL_RATIO}); "
          f"1 vs 2 workers max diff {diff:g}; load {result['load_average_1m_range']}; wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
