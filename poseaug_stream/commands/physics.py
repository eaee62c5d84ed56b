"""``poseaug physics ...`` (PoseAugment stage 2), ``poseaug plot forces`` and ``poseaug bench physics``.

For commands that run stage 2 after stage 1 (``poseaug augment``): :func:`add_physics_options`
adds the options, :func:`run_physics` optimises the written files in place (resumable).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from poseaug_stream.utils.signals import stoppable


def _positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def _add_config_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", type=Path, default=None,
                   help="TOML file with PhysicsConfig fields (top level or a [physics] table)")
    p.add_argument("--mass-kg", type=float, default=None, help="body mass (default: the skeleton's, 71.8 kg neutral)")
    p.add_argument("--position-target", choices=("position", "velocity"), default=None,
                   help="joint-position PD target: smoothed reference positions (default) or the paper's v_ref*dt")
    p.add_argument("--support", choices=("speed", "power"), default=None,
                   help="stationary support: speed * vertical force <= delta (default) or the paper's "
                        "|velocity . force| <= delta (lets a sliding or swinging joint push at right angles)")
    p.add_argument("--fps", type=float, default=60.0,
                   help="simulation rate: the input is resampled to it when different (default 60, the paper's)")
    # The names are data in config.py; kept literal here so building the parser imports nothing heavy.
    p.add_argument("--qp-solver", choices=("daqp", "proxqp", "proxqp_warm", "quadprog", "piqp"), default=None,
                   help="per-frame QP solver: daqp (default: dual active set, warm started from the previous "
                        "frame), proxqp (the former default), proxqp_warm, quadprog, piqp; all but proxqp need "
                        "the physics extra")


def register(groups) -> None:
    g = groups.group("physics", "PoseAugment stage 2: physical optimisation (Pinocchio + a dense QP: DAQP)")
    p = g.add_parser("optimize", help="physically optimise one motion: poses, reaction forces, torques")
    p.add_argument("input", type=Path, help="motion .npz (our format)")
    p.add_argument("-o", "--output", required=True, type=Path, help="optimised motion .npz to write")
    p.add_argument("--report-json", type=Path, default=None,
                   help="write jitter_in/jitter_out (100 m/s^3), frames_per_s, fallback_frames, ... here")
    p.add_argument("--implementation", choices=("ours", "reference"), default="ours",
                   help="reference = the straightforward three-block formulation (slow; for checks)")
    _add_config_args(p)
    p.set_defaults(func=_optimize)

    p = g.add_parser("batch", help="optimise many motions in parallel (worker processes or Ray), resumable",
                     description="Physically optimise every input into OUTPUT_DIR/<name>.npz, one sequence per "
                     "worker at a time; each output is written whole as its sequence finishes, and a rerun skips "
                     "the outputs already optimised. Ctrl-C or SIGTERM stops the workers within seconds, keeping "
                     "what was written (exit 130/143).")
    p.add_argument("inputs", nargs="+", type=Path, help="motion .npz files")
    p.add_argument("-o", "--output-dir", required=True, type=Path, help="folder for <name>.npz outputs")
    p.add_argument("--executor", choices=("process", "ray", "serial"), default="process",
                   help="worker processes on this machine (default), Ray tasks, or this process only")
    p.add_argument("--workers", type=_positive_int, default=None,
                   help="worker processes (default: usable cores), or CPUs of a local Ray instance")
    p.add_argument("--ray-address", default=None, help="Ray cluster address (default: running or local instance)")
    p.add_argument("--no-resume", action="store_true", help="redo outputs that already exist")
    p.add_argument("--report-json", type=Path, default=None,
                   help="write per-sequence and total jitter (100 m/s^3), frames/s, fallback frames, failures here")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    _add_config_args(p)
    p.set_defaults(func=_batch)

    plot = groups.group("plot", "plots (PNG)")
    p = plot.add_parser("forces", help="vertical foot reaction forces over time and force arrows on a few frames")
    p.add_argument("motion", type=Path, help="motion written by 'poseaug physics optimize'")
    p.add_argument("-o", "--output", required=True, type=Path, help="PNG to write")
    p.add_argument("--frames", default=None, help="comma-separated frames to draw (default: 4 picked)")
    p.set_defaults(func=_plot_forces)

    bench = groups.group("bench", "benchmarks")
    p = bench.add_parser("physics", help="stage 2 speed: ours vs the straightforward formulation, same run")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--seconds", type=float, default=10.0, help="length of the benchmark motion (60 Hz)")
    p.add_argument("--repeats", type=_positive_int, default=1, help="best of N runs per implementation")
    p.add_argument("-o", "--output", type=Path, default=None, help="also write the full result JSON here")
    p.set_defaults(func=_bench)


def add_physics_options(p: argparse.ArgumentParser) -> None:
    """Stage 2 options for a command that runs it on the files it wrote (see :func:`run_physics`)."""
    p.add_argument("--physics-executor", choices=("process", "ray", "serial"), default="process",
                   help="where stage 2 runs: worker processes (default), Ray tasks, or in this process")
    p.add_argument("--physics-workers", type=_positive_int, default=None,
                   help="stage 2 worker processes (default: usable cores), or CPUs of a local Ray instance")
    p.add_argument("--ray-address", default=None, help="Ray cluster address for --physics-executor ray")
    p.add_argument("--physics-config", type=Path, default=None, help="TOML file with PhysicsConfig fields")


def run_physics(paths: list[Path], args: argparse.Namespace, progress: bool = True) -> dict:
    """Stage 2 in place on ``paths`` with the options of :func:`add_physics_options`; files that
    already carry stage 2's outputs are skipped. Returns the batch report as a dict (jitter in
    and out, frames/s, fallback frames, failures)."""
    from poseaug_stream.augment.physics.executors import optimize_files

    ns = argparse.Namespace(config=args.physics_config, mass_kg=None, position_target=None, support=None)
    report = optimize_files(paths, paths, _config(ns), executor=args.physics_executor, workers=args.physics_workers,
                            ray_address=args.ray_address, resume=True, progress=progress)
    return report.as_dict()


def _config(args: argparse.Namespace):
    from poseaug_stream.augment.physics.config import PhysicsConfig
    from poseaug_stream.errors import InputError

    fields: dict = {}
    if args.config is not None:
        if sys.version_info >= (3, 11):
            import tomllib
        else:  # pragma: no cover
            import tomli as tomllib
        from poseaug_stream.utils.input_files import read_input_text

        try:
            data = tomllib.loads(read_input_text(args.config, what="config file"))
        except (ValueError, RecursionError) as exc:  # RecursionError: nested too deeply
            raise InputError(args.config, None, f"not a readable TOML file ({exc or 'nested too deeply'})") from None
        section = data.get("physics", data)
        if not isinstance(section, dict):
            raise InputError(args.config, "physics", f"must be a table, got {type(section).__name__}")
        fields.update(section)
    if args.mass_kg is not None:
        fields["body_mass_kg"] = args.mass_kg
    if args.position_target is not None:
        fields["position_target"] = args.position_target
    if getattr(args, "support", None) is not None:
        fields["support_constraint"] = args.support
    if getattr(args, "qp_solver", None) is not None:
        fields["qp_solver"] = args.qp_solver
    try:
        return PhysicsConfig.from_dict(fields)
    except (TypeError, ValueError) as exc:
        raise InputError(args.config or "command line", None, str(exc)) from exc


def _read(path: Path, fps: float):
    from poseaug_stream.data.motion import load_motion
    from poseaug_stream.data.resample import resample_motion

    m = load_motion(path)
    return resample_motion(m, fps) if abs(m.fps - fps) > 1e-9 else m


def _optimize(args: argparse.Namespace) -> int:
    from poseaug_stream.augment.physics.optimize import motion_jitter, optimize_motion
    from poseaug_stream.data.motion import save_motion
    from poseaug_stream.utils.atomic import atomic_write_json

    config = _config(args)
    motion = _read(args.input, args.fps)
    result = optimize_motion(motion, config, implementation=args.implementation)
    save_motion(args.output, result.motion)
    report = {"input": str(args.input), "output": str(args.output), "frames": motion.num_frames, "fps": motion.fps,
              "jitter_in": motion_jitter(motion), "jitter_out": motion_jitter(result.motion),
              "jitter_unit": "100 m/s^3",
              "frames_per_s": result.frames_per_s, "seconds": result.seconds,
              "fallback_frames": result.fallback_frames, "mean_iterations": result.mean_iterations,
              "implementation": args.implementation, "qp_solver": config.qp_solver, "config": config.to_dict()}
    if args.report_json is not None:
        atomic_write_json(args.report_json, report)
    print(f"wrote {args.output}: {motion.num_frames} frames, jitter {report['jitter_in']:.2f} -> "
          f"{report['jitter_out']:.2f} (100 m/s^3), {result.fallback_frames} fallback frames, "
          f"{result.frames_per_s:.0f} frames/s")
    return 0


@stoppable("the optimised files written so far are kept: run the same command again to resume")
def _batch(args: argparse.Namespace) -> int:
    from poseaug_stream.augment.physics.executors import optimize_files
    from poseaug_stream.errors import InputError
    from poseaug_stream.utils.atomic import atomic_write_json

    config = _config(args)
    if abs(args.fps - 60.0) > 1e-9:
        raise InputError("--fps", None, "batch runs on the files' own rate; resample them first")
    names = [p.stem for p in args.inputs]
    if len(set(names)) != len(names):
        raise InputError(args.output_dir, None, "two inputs share a file name; outputs would collide")
    outputs = [args.output_dir / f"{n}.npz" for n in names]
    report = optimize_files(args.inputs, outputs, config, executor=args.executor, workers=args.workers,
                            ray_address=args.ray_address, resume=not args.no_resume, progress=not args.no_progress)
    out = report.as_dict()
    out["executor"] = args.executor
    if args.report_json is not None:
        atomic_write_json(args.report_json, out)
    jitter = ("jitter n/a" if out["jitter_in"] is None or out["jitter_out"] is None
              else f"jitter {out['jitter_in']:.2f} -> {out['jitter_out']:.2f}")
    speed = ("nothing optimised in this run (no speed measured)" if out["frames_per_s"] is None
             else f"{out['frames_per_s']:.0f} frames/s per worker")
    print(f"{out['sequences'] - out['skipped']} optimised, {out['skipped']} already done, {out['failed']} failed; "
          f"{out['frames']} frames, {jitter}, {out['fallback_frames']} fallback frames, {speed}")
    return 1 if report.failed else 0


def _plot_forces(args: argparse.Namespace) -> int:
    from poseaug_stream.augment.physics.plot import plot_forces
    from poseaug_stream.data.motion import load_motion
    from poseaug_stream.errors import InputError

    frames = None
    if args.frames:
        try:
            frames = [int(f) for f in args.frames.split(",")]
        except ValueError as exc:
            raise InputError("--frames", None, f"expected comma-separated integers, got {args.frames!r}") from exc
    drawn = plot_forces(load_motion(args.motion), args.output, frames)
    print(f"wrote {args.output} (frames {', '.join(map(str, drawn))})")
    return 0


def _bench(args: argparse.Namespace) -> int:
    from poseaug_stream.augment.physics.bench import run_benchmark
    from poseaug_stream.utils.atomic import atomic_write_json

    result = run_benchmark(seconds=args.seconds, repeats=args.repeats)
    if args.output is not None:
        atomic_write_json(args.output, result)
    if args.json:
        print(json.dumps(result))
    else:
        print(f"ours {result['ours_fps']:.0f} frames/s, reference {result['reference_fps']:.0f} frames/s, "
              f"ratio {result['ratio']:.1f}x (CPU time: {result['cpu_ratio']:.1f}x), {result['frames']} frames")
    return 0
