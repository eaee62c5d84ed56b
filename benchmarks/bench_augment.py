"""Stage-1 augmentation speed: today's generation loop against the one it replaced, in one run.

Usage::

    .venv/bin/python benchmarks/bench_augment.py [--vae models/motion_prior_bandai_ds2.pt]
        [--data DATASET_DIR --split test] [--times 4] [--threads 1] [--repeats 3]
        [--batch-clips 6,18,54] [--baseline-ref 4bf5637] [--out benchmarks/results/augment.json]

The committed result used the Bandai Namco dataset-1 test split (18 clips, 6,088 frames), built with
``poseaug dataset build ../shared/mocap/bandai_namco_ds1 -o /tmp/h15_bandai_ds`` (seed 0 split),
and the shipped prior.

The baseline is the generation code as it was at ``--baseline-ref`` (``generate.py`` and
``representation.py`` read with ``git show`` into a temporary module), run on the same model, clips
and seed in the same process. Timed runs of the two alternate (baseline first on odd repetitions)
and the medians are reported, so the load of a shared machine hits both alike; the load average is
recorded before and after. Both must give the same copies: the largest difference of the rebuilt
local rotations is reported (0.0 = bitwise).

* **batched**: all clips x copies in one pass (``augment_motions``), at the sizes of
  ``--batch-clips`` (the clips of ``--split``, then the dataset's other splits when more are asked);
* **unbatched**: one clip and one copy at a time, today's code (the row the batching is judged by);
* **profile**: one run of each under ``torch.profiler``, CPU time per part of a generation step
  (encoder, MoE gating, MoE expert layers, the rest of the decoder, refinement, best-of-N, the
  step's glue, frames <-> poses) split into matrix products and everything else, plus the Python
  overhead (wall time not spent in any torch operator).

Without ``--vae`` the shipped prior is used when present, else an untrained model (speed does not
depend on the weights); without ``--data`` twelve 10-second hand-made clips are generated. Frames/s
counts output frames (copies x source frames) per second of wall time.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import importlib.util
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from types import ModuleType

import numpy as np
import torch

from poseaug_stream.augment import generate as current
from poseaug_stream.augment.generate import GenerationConfig, augment_motions
from poseaug_stream.augment.representation import FrameNormalizer, motion_to_frames
from poseaug_stream.augment.vae import MotionVAE, load_vae
from poseaug_stream.body.rotations import axis_angle_to_matrix
from poseaug_stream.data.motion import MotionSequence, load_motion
from poseaug_stream.utils.atomic import atomic_write_json
from poseaug_stream.utils.machine import LoadRecord, cpu_model, judge_goal

ROOT = Path(__file__).resolve().parents[1]
SHIPPED_PRIOR = ROOT / "models" / "motion_prior_bandai_ds2.pt"
# The last commit of the generation loop before it skipped finished windows (issue 19).
BASELINE_REF = "4bf56377b7d25e14d855f9c581f87c24e6c90cbb"
GOAL_FPS = 5000.0  # issue 19: stage 1 >= 5,000 frames/s batched on one thread
MATMUL_OPS = ("aten::mm", "aten::addmm", "aten::bmm")


def synthetic_clips(n: int, seconds: float, fps: float = 60.0) -> list[MotionSequence]:
    """Smooth joint swings with a walking root (stand-in when no dataset is given)."""
    out = []
    for s in range(n):
        rng = np.random.default_rng(s)
        t = np.arange(int(seconds * fps)) / fps
        axis = rng.normal(size=(24, 3))
        axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
        amp, freq, phase = rng.uniform(0.05, 0.5, (24, 1)), rng.uniform(0.5, 1.5, (24, 1)), rng.uniform(0, 6, (24, 1))
        ang = amp * np.sin(2 * np.pi * freq * t + phase)
        aa = (ang[..., None] * axis[:, None]).transpose(1, 0, 2)
        trans = np.stack([0.1 * np.sin(t), 0.9 + 0 * t, 1.2 * t], -1)
        out.append(MotionSequence(axis_angle_to_matrix(aa), trans, fps, name=f"synthetic{s}"))
    return out


def machine_info(threads: int) -> dict:
    return {"cpu": cpu_model(), "cores": os.cpu_count(), "torch_threads": threads, "torch": torch.__version__,
            "python": sys.version.split()[0], "platform": platform.platform(),
            "load_avg_1min": os.getloadavg()[0] if hasattr(os, "getloadavg") else None}


def load_baseline(ref: str, workdir: Path) -> ModuleType:
    """``generate.py`` as of git ``ref`` as a module, importing ``representation.py`` and ``vae.py`` of
    the same ref (so the baseline runs the network layers' code of then, too)."""
    def show(path: str) -> str:
        try:
            return subprocess.run(["git", "-C", str(ROOT), "show", f"{ref}:{path}"], check=True,
                                  capture_output=True, text=True).stdout
        except (OSError, subprocess.CalledProcessError) as exc:
            raise SystemExit(f"bench_augment: error: cannot read {path} at {ref} with git ({exc}); "
                             "the baseline needs a git checkout") from exc

    def load(name: str, source: str) -> ModuleType:
        path = workdir / f"{name}.py"
        path.write_text(source)
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module  # dataclasses look their module up while the class is built
        spec.loader.exec_module(module)
        return module

    rep = "poseaug_stream.augment.representation import", "baseline_representation import"
    vae = "poseaug_stream.augment.vae import", "baseline_vae import"
    load("baseline_representation", show("poseaug_stream/augment/representation.py"))
    load("baseline_vae", show("poseaug_stream/augment/vae.py").replace(*rep))
    return load("baseline_generate", show("poseaug_stream/augment/generate.py").replace(*rep).replace(*vae))


def baseline_model(model: MotionVAE) -> torch.nn.Module:
    """``model``'s weights in the baseline's own MotionVAE class (its layers' code as of the ref)."""
    vae = sys.modules["baseline_vae"]
    old = vae.MotionVAE(vae.VAEConfig(**model.config.__dict__))
    old.load_state_dict(model.state_dict())
    return old.eval()


def max_rotation_diff(a: list[list[MotionSequence]], b: list[list[MotionSequence]]) -> float:
    return max(float(np.abs(x.rotations - y.rotations).max()) for xs, ys in zip(a, b) for x, y in zip(xs, ys))


def timed(module: ModuleType, model: torch.nn.Module, clips: list[MotionSequence], fps: float,
          cfg: GenerationConfig) -> tuple[float, float, list[list[MotionSequence]]]:
    """(wall seconds, CPU seconds of this process, copies) of one ``augment_motions`` call."""
    c0, t0 = time.process_time(), time.perf_counter()
    out = module.augment_motions(model, clips, fps, module.GenerationConfig(**cfg.__dict__))
    return time.perf_counter() - t0, time.process_time() - c0, out


def compare(paths: dict[str, tuple[ModuleType, torch.nn.Module]], clips: list[MotionSequence], fps: float,
            cfg: GenerationConfig, repeats: int) -> dict:
    """Interleaved timed runs of every (module, model) path -> medians, frames/s and the copies' difference."""
    frames = sum(c.num_frames for c in clips) * cfg.times
    walls: dict[str, list[float]] = {k: [] for k in paths}
    cpus: dict[str, list[float]] = {k: [] for k in paths}
    outs: dict[str, list] = {}
    names = list(paths)
    for r in range(repeats):
        for name in (names if r % 2 == 0 else names[::-1]):
            wall, cpu, outs[name] = timed(*paths[name], clips, fps, cfg)
            walls[name].append(wall)
            cpus[name].append(cpu)
    res: dict = {"clips": len(clips), "output_frames": frames, "repeats": repeats}
    for name in names:
        med = statistics.median(walls[name])
        cpu_med = statistics.median(cpus[name])
        res[name] = {"seconds_median": round(med, 3), "seconds": [round(x, 3) for x in walls[name]],
                     "frames_per_s": round(frames / med, 1),
                     # one thread: frames per second of this process's CPU time, less hit by waiting for a core
                     "cpu_seconds_median": round(cpu_med, 3), "frames_per_cpu_s": round(frames / cpu_med, 1),
                     "cpu_share": round(sum(cpus[name]) / sum(walls[name]), 3)}
    res["speedup"] = round(res["baseline"]["seconds_median"] / res["current"]["seconds_median"], 3)
    res["speedup_cpu_time"] = round(res["baseline"]["cpu_seconds_median"] / res["current"]["cpu_seconds_median"], 3)
    diff = max_rotation_diff(outs["baseline"], outs["current"])
    res["max_abs_rotation_diff"] = diff
    res["bitwise_equal"] = diff == 0.0
    return res


@contextlib.contextmanager
def scopes(module: ModuleType, model: torch.nn.Module):
    """Label the parts of a generation step for the profiler (wrappers removed afterwards)."""
    def wrap(fn, label):
        @functools.wraps(fn)
        def inner(*a, **k):
            with torch.profiler.record_function(label):
                return fn(*a, **k)
        return inner

    saved_mod = {}
    names = {"generate_windows": "stage1::generate_windows", "refine_frames": "stage1::refine",
             "_refine_": "stage1::refine", "select_closest": "stage1::best_of_n", "closest_index": "stage1::best_of_n",
             "motion_to_frames": "stage1::frames<->poses", "rebuild_motion": "stage1::frames<->poses",
             "rebuild_copies": "stage1::frames<->poses"}
    for attr, label in names.items():
        if hasattr(module, attr):
            saved_mod[attr] = getattr(module, attr)
            setattr(module, attr, wrap(saved_mod[attr], label))
    parts = {"encode": (model, "stage1::encoder"), "decode": (model, "stage1::decoder")}
    if hasattr(model, "gate"):
        parts.update({"gate": (model.gate, "stage1::moe_gating"), "dec_hidden": (model.dec_hidden, "stage1::moe_experts"),
                      "dec_out": (model.dec_out, "stage1::moe_experts")})
    saved_fwd = []
    for attr, (obj, label) in parts.items():
        fn_name = attr if attr in ("encode", "decode") else "forward"
        saved_fwd.append((obj, fn_name, fn_name in obj.__dict__, getattr(obj, fn_name)))
        setattr(obj, fn_name, wrap(getattr(obj, fn_name), label))
    try:
        yield
    finally:
        for attr, fn in saved_mod.items():
            setattr(module, attr, fn)
        for obj, fn_name, had, fn in saved_fwd:
            if had:
                setattr(obj, fn_name, fn)
            else:
                delattr(obj, fn_name)


def profile_split(module: ModuleType, model: torch.nn.Module, clips: list[MotionSequence], fps: float,
                  cfg: GenerationConfig) -> dict:
    """CPU ms per labelled part (innermost label wins), matrix products apart, and Python overhead."""
    from torch.profiler import ProfilerActivity, profile

    with scopes(module, model), profile(activities=[ProfilerActivity.CPU]) as prof:
        t0 = time.perf_counter()
        module.augment_motions(model, clips, fps, module.GenerationConfig(**cfg.__dict__))
        wall = time.perf_counter() - t0
    parts: dict[str, dict[str, float]] = {}
    op_total_us = 0.0
    for ev in prof.events():
        if ev.name.startswith("stage1::") or ev.name.startswith("ProfilerStep"):
            continue
        op_total_us += ev.self_cpu_time_total
        label, parent = "outside generation (window assembly, MotionSequence)", ev.cpu_parent
        while parent is not None:
            if parent.name.startswith("stage1::"):
                label = parent.name.removeprefix("stage1::")
                if label == "generate_windows":
                    label = "step glue (inputs, reparameterisation, z-scoring, gather)"
                break
            parent = parent.cpu_parent
        kind = "matmul_ms" if ev.name in MATMUL_OPS else "other_ms"
        slot = parts.setdefault(label, {"matmul_ms": 0.0, "other_ms": 0.0})
        slot[kind] += ev.self_cpu_time_total / 1e3
    parts = {k: {kk: round(vv, 1) for kk, vv in v.items()} for k, v in sorted(parts.items())}
    matmul = sum(v["matmul_ms"] for v in parts.values())
    other = sum(v["other_ms"] for v in parts.values())
    return {"wall_ms_profiled": round(wall * 1e3, 1), "parts": parts, "matmul_ms": round(matmul, 1),
            "other_ops_ms": round(other, 1),
            # wall time in no operator: the interpreter, argument parsing, dispatch (and profiler cost)
            "python_overhead_ms": round(max(wall * 1e3 - op_total_us / 1e3, 0.0), 1),
            "matmul_share": round(matmul / (wall * 1e3), 3)}


def dataset_clips(data: Path, split: str, count: int) -> list[MotionSequence]:
    """The first ``count`` clips of ``split``, then of the other splits (the batch-size sweep needs more)."""
    from poseaug_stream.data.dataset import load_dataset

    ds = load_dataset(data)
    order = [split] + [s for s in ("train", "val", "test") if s != split]
    paths = [p for s in order for p in ds.files(s)]
    return [load_motion(p) for p in paths[:count]]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vae", type=Path, default=SHIPPED_PRIOR if SHIPPED_PRIOR.exists() else None)
    ap.add_argument("--data", type=Path)
    ap.add_argument("--split", default="test")
    ap.add_argument("--times", type=int, default=4)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--max-clips", type=int, default=40, help="clips of the main comparison (and the unbatched path)")
    ap.add_argument("--repeats", type=int, default=3, help="interleaved repetitions of the main comparison")
    ap.add_argument("--batch-clips", default="6,18,54", help="clip counts of the batch-size sweep ('' to skip)")
    ap.add_argument("--baseline-ref", default=BASELINE_REF, help="git ref of the baseline generation code")
    ap.add_argument("--no-unbatched", action="store_true", help="skip the one-clip-one-copy run")
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "augment.json")
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    sweep = [int(x) for x in args.batch_clips.split(",") if x.strip()]
    load_before = LoadRecord.current()
    load_avg_before = list(os.getloadavg()) if hasattr(os, "getloadavg") else None

    if args.data is not None:
        pool = dataset_clips(args.data, args.split, max([args.max_clips] + sweep))
        from poseaug_stream.data.dataset import load_dataset

        n_split = len(list(load_dataset(args.data).files(args.split)))
        clips = pool[:min(args.max_clips, n_split)]
        source = f"{args.data} ({args.split})"
    else:
        pool = synthetic_clips(max([12] + sweep), 10.0)
        clips = pool[:12]
        source = "synthetic (12 x 10 s)"
    if args.vae is not None:
        loaded = load_vae(args.vae)
        model, fps = loaded.model, loaded.fps
    else:
        torch.manual_seed(0)
        model = MotionVAE(normalizer=FrameNormalizer.fit([motion_to_frames(c, torch.float32) for c in clips]))
        fps = clips[0].fps
    cfg = GenerationConfig(times=args.times)

    with tempfile.TemporaryDirectory() as tmp:
        baseline = load_baseline(args.baseline_ref, Path(tmp))
        paths = {"baseline": (baseline, baseline_model(model)), "current": (current, model)}
        for m, net in paths.values():  # warm-up (allocator, MKL packing, first-call costs)
            m.augment_motions(net, clips[:1], fps, m.GenerationConfig(times=1, window=20))
        main_cmp = compare(paths, clips, fps, cfg, args.repeats)
        batches = [compare(paths, pool[:b], fps, cfg, 2) for b in sweep if b <= len(pool)]
        prof = {name: profile_split(m, net, clips, fps, cfg) for name, (m, net) in paths.items()}

    unbatched = None
    if not args.no_unbatched:
        one = GenerationConfig(times=1)
        t0 = time.perf_counter()
        for clip in clips:
            for k in range(args.times):
                augment_motions(model, [clip], fps, GenerationConfig(**{**one.__dict__, "seed": k}))
        unbatched_s = time.perf_counter() - t0
        unbatched = {"seconds": round(unbatched_s, 3), "frames_per_s": round(main_cmp["output_frames"] / unbatched_s, 1)}

    fps_now = main_cmp["current"]["frames_per_s"]
    cpu_share = main_cmp["current"]["cpu_share"]
    result = {
        "benchmark": "augment (stage 1, no physics)",
        "command": "python benchmarks/bench_augment.py " + " ".join(argv if argv is not None else sys.argv[1:]),
        "source": source, "clips": len(clips), "output_frames": main_cmp["output_frames"], "times": args.times,
        "candidates": cfg.candidates, "window": cfg.window, "vae": str(args.vae) if args.vae else "untrained",
        "baseline_ref": args.baseline_ref,
        "batched": {"seconds": main_cmp["current"]["seconds_median"], "frames_per_s": fps_now,
                    "frames_per_cpu_s": main_cmp["current"]["frames_per_cpu_s"]},
        "baseline_batched": {"seconds": main_cmp["baseline"]["seconds_median"],
                             "frames_per_s": main_cmp["baseline"]["frames_per_s"],
                             "frames_per_cpu_s": main_cmp["baseline"]["frames_per_cpu_s"]},
        "speedup_vs_baseline": main_cmp["speedup"],
        "speedup_vs_baseline_cpu_time": main_cmp["speedup_cpu_time"],
        "same_outputs": {"max_abs_rotation_diff": main_cmp["max_abs_rotation_diff"],
                         "bitwise_equal": main_cmp["bitwise_equal"]},
        "main": main_cmp,
        "batch_sizes": batches,
        "profile": prof,
        # One thread: its CPU time is the work done, what wall time would be with a core to itself
        # (an upper bound, as a busy sibling hyper-thread also slows it). Both verdicts are recorded.
        "goal": judge_goal({"frames_per_s_min": GOAL_FPS, "met": fps_now >= GOAL_FPS,
                            "frames_per_cpu_s": main_cmp["current"]["frames_per_cpu_s"],
                            "met_on_cpu_time": main_cmp["current"]["frames_per_cpu_s"] >= GOAL_FPS},
                           LoadRecord(load_before.load_average_1m, load_before.usable_cores, cpu_share)),
        "load_average_before": load_avg_before,
        "load_average_after": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
        "machine": machine_info(args.threads),
    }
    if unbatched is not None:
        result["unbatched"] = unbatched
        result["speedup"] = round(unbatched["seconds"] / main_cmp["current"]["seconds_median"], 2)
    atomic_write_json(args.out, result)
    print(json.dumps({k: result[k] for k in ("batched", "baseline_batched", "speedup_vs_baseline",
                                             "speedup_vs_baseline_cpu_time", "same_outputs",
                                             "load_average_before", "load_average_after")}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
