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


# Stage 2 as it was before the solver work (ProxQP, the former assembly): "today" in the results.
TODAY_REF = "306715c"
TODAY_NOTE = "ProxQP, former assembly"
_TODAY_CHILD = """
import json, sys, time
import numpy as np
sys.path.insert(0, sys.argv[1])
import poseaug_stream
assert poseaug_stream.__file__.startswith(sys.argv[1]), poseaug_stream.__file__
from poseaug_stream.augment.physics.model import build_body_model
from poseaug_stream.augment.physics.optimize import optimize_motion
from poseaug_stream.data.motion import load_motion
m = load_motion(sys.argv[2])
body = build_body_model(m.skeleton())
c0, w0 = time.process_time(), time.perf_counter()
r = optimize_motion(m, body=body)
cpu, wall = time.process_time() - c0, time.perf_counter() - w0
np.savez(sys.argv[3], positions=r.motion.forward_kinematics()[1], forces=r.motion.extras["reaction_forces_n"])
print(json.dumps({"cpu_s": cpu, "wall_s": wall}))
"""


def today_runner(ref: str, workdir: Path):
    """``motion -> timings and outputs`` of stage 2 at git ``ref`` (its package extracted with
    ``git archive`` into ``workdir``), each call one child process timing itself."""
    import subprocess
    import sys

    import numpy as np

    from poseaug_stream.data.motion import save_motion

    repo = Path(__file__).resolve().parent.parent
    tree = workdir / f"tree_{ref}"
    if not tree.is_dir():
        tree.mkdir(parents=True)
        archive = subprocess.run(["git", "-C", str(repo), "archive", ref, "poseaug_stream"], check=True,
                                 capture_output=True).stdout
        subprocess.run(["tar", "-x", "-C", str(tree)], input=archive, check=True)

    def run(motion):
        src = workdir / f"{motion.name}.npz"
        if not src.is_file():
            save_motion(src, motion)
        out = workdir / f"{motion.name}.today.npz"
        proc = subprocess.run([sys.executable, "-c", _TODAY_CHILD, str(tree), str(src), str(out)], check=True,
                              capture_output=True, text=True)
        timing = json.loads(proc.stdout.strip().splitlines()[-1])
        with np.load(out) as z:
            return {**timing, "positions": z["positions"], "forces": z["forces"]}

    return run


def solvers(args) -> dict:
    import tempfile

    motions = solver_motions(args.captured, seconds=args.seconds)
    with tempfile.TemporaryDirectory(prefix="bench_physics_today_") as tmp:
        today = today_runner(args.today_ref, Path(tmp)) if args.today_ref else None
        result = run_solver_benchmark(motions, repeats=args.solver_repeats, today=today)
    result["today_ref"] = args.today_ref
    result["today_note"] = args.today_note
    result["assembly_note"] = "bordered Gram product, its Cholesky, rows"
    result["command"] = (f"python benchmarks/bench_physics.py --solvers-only --seconds {args.seconds:g} "
                         f"--solver-repeats {args.solver_repeats} --captured {args.captured} "
                         f"--today-ref {args.today_ref}"
                         + (f" --today-note '{args.today_note}'" if args.today_note != TODAY_NOTE else ""))
    atomic_write_json(args.solvers_output, result)
    for m in result["motions"]:
        parts = [f"{name} {r['cpu_frames_per_s']:.0f}/s ({r['cpu_ratio_vs_proxqp']:.2f}x proxqp"
                 + (f", {r['cpu_ratio_vs_today']:.2f}x today)" if "cpu_ratio_vs_today" in r else ")")
                 for name, r in m["solvers"].items()]
        if "today" in m:
            parts.append(f"today ({args.today_ref}) {m['today']['cpu_frames_per_s']:.0f}/s")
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
    ap.add_argument("--today-ref", default=TODAY_REF,
                    help="git commit of stage 2 before the solver work, timed in the same run ('' to skip)")
    ap.add_argument("--today-note", default=TODAY_NOTE,
                    help="what the --today-ref code is, for the report (solver, assembly)")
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
