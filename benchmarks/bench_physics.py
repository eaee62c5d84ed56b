"""Stage 2 speed: our reduced QP vs the straightforward three-block formulation, same run.

Usage: .venv/bin/python benchmarks/bench_physics.py [--seconds 10] [--repeats 3]
       [--augmented AUG_DIR --originals SRC_DIR]   (jitter: original / VAE-only / optimised)
       .venv/bin/python benchmarks/bench_physics.py --solvers-only [--solver-repeats 5]
Writes benchmarks/results/physics.json (numbers, motion, machine: CPU, cores, versions, load)
and benchmarks/results/physics_forces_stairs_up.png (the force figure on a generated stair
climb), and prints a one-line summary. Frames per second are per core (one sequence, one process).

The QP solver comparison (DAQP, ProxQP, ProxQP warm, quadprog, PIQP; ratios against ProxQP,
stage 2's solver before DAQP, interleaved in one run; a per-phase CPU profile) runs on a
captured dataset-1 walk (--captured, from the shared mocap folder) and the generated walk with
VAE-like noise, and writes benchmarks/results/bench_physics_qp.json (--solvers-output).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from poseaug_stream.augment.physics.bench import (
    CAPTURED_CLIP,
    jitter_acceptance,
    run_benchmark,
    run_solver_benchmark,
    solver_motions,
    stairs_figure,
)
from poseaug_stream.utils.atomic import atomic_write_json

RESULTS = Path(__file__).resolve().parent / "results" / "physics.json"
FIGURE = RESULTS.with_name("physics_forces_stairs_up.png")
SOLVER_RESULTS = RESULTS.with_name("bench_physics_qp.json")
CAPTURED = Path("/work/shared/mocap/bandai_namco_ds1") / CAPTURED_CLIP


def solvers(args) -> dict:
    motions = solver_motions(args.captured, seconds=args.seconds)
    result = run_solver_benchmark(motions, repeats=args.solver_repeats)
    result["command"] = (f"python benchmarks/bench_physics.py --solvers-only --seconds {args.seconds:g} "
                         f"--solver-repeats {args.solver_repeats} --captured {args.captured}")
    atomic_write_json(args.solvers_output, result)
    for m in result["motions"]:
        parts = [f"{name} {r['cpu_frames_per_s']:.0f}/s ({r['cpu_ratio_vs_proxqp']:.2f}x)"
                 for name, r in m["solvers"].items()]
        print(f"{m['motion']} ({m['frames']} frames, CPU time): " + ", ".join(parts))
    print(f"load average before {result['load_average_before']}, after {result['load_average_after']}; "
          f"wrote {args.solvers_output}")
    return result


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="benchmark motion length at 60 Hz")
    ap.add_argument("--repeats", type=int, default=3, help="best of N runs per implementation")
    ap.add_argument("-o", "--output", type=Path, default=RESULTS)
    ap.add_argument("--json", action="store_true", help="print the full result")
    ap.add_argument("--augmented", type=Path, default=None,
                    help="stage 1 output folder (poseaug augment --no-physics) for the jitter acceptance")
    ap.add_argument("--originals", type=Path, default=None, help="folder of their source clips (<stem>.npz)")
    ap.add_argument("--solvers-only", action="store_true", help="only the QP solver comparison")
    ap.add_argument("--solver-repeats", type=int, default=5, help="interleaved repetitions per solver and motion")
    ap.add_argument("--captured", type=Path, default=CAPTURED, help="captured BVH clip for the solver comparison")
    ap.add_argument("--solvers-output", type=Path, default=SOLVER_RESULTS)
    args = ap.parse_args()
    if args.solvers_only:
        solvers(args)
        return 0
    result = run_benchmark(seconds=args.seconds, repeats=args.repeats)
    result["stairs_figure"] = {"path": str(FIGURE.relative_to(RESULTS.parent.parent)), **stairs_figure(FIGURE)}
    result["command"] = f"python benchmarks/bench_physics.py --seconds {args.seconds:g} --repeats {args.repeats}"
    if args.augmented is not None:
        result["acceptance"] = jitter_acceptance(args.augmented, args.originals or args.augmented)
        result["command"] += f" --augmented {args.augmented} --originals {args.originals}"
    atomic_write_json(args.output, result)
    solvers(args)
    if args.json:
        print(json.dumps(result, indent=2))
    print(f"ours {result['ours_fps']:.0f} frames/s, reference {result['reference_fps']:.0f} frames/s, "
          f"ratio {result['ratio']:.1f}x (CPU-time ratio {result['cpu_ratio']:.1f}x); load average "
          f"{result['load_average_before']}; wrote {args.output}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
