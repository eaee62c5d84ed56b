"""Speed of stage 2: our reduced QP against the straightforward three-block formulation.

Both run the same loop on the same motion in the same process, one after the other, with
single-threaded BLAS (:mod:`.blas`). Reported: frames per second by wall clock and by this
process's CPU time (the second is steadier on a shared machine), the ratio, and how far the two
results are apart. The goal verdict carries the machine's load (a goal is judged on a quiet
machine; under load it says so, and is logged as a warning).
"""

from __future__ import annotations

import logging
import os
import platform
import time

import numpy as np

from poseaug_stream.augment.physics.config import PhysicsConfig
from poseaug_stream.data.motion import MotionSequence
from poseaug_stream.utils.machine import LoadRecord, cpu_model, cpu_share, judge_goal, usable_cores
from poseaug_stream.units import GRAVITY_M_S2

log = logging.getLogger(__name__)

GOAL_FPS = 600.0   # whole stage, one core: 10x real time at 60 Hz


def benchmark_motion(seconds: float = 10.0, seed: int = 0, jitter_rad: float = 0.01) -> MotionSequence:
    """A generated walk (or, without the generator, a swinging body) with smooth-ish joint noise
    of ``jitter_rad`` (the kind of input stage 2 gets from the VAE)."""
    from scipy.ndimage import gaussian_filter1d

    from poseaug_stream.body.rotations import axis_angle_to_matrix

    try:
        from poseaug_stream.data.procedural import generate_motion

        base = generate_motion("walk", seconds=seconds, seed=seed)
    except ImportError:
        base = _swing(int(round(seconds * 60.0)), seed)
    rng = np.random.default_rng(seed)
    noise = gaussian_filter1d(rng.normal(size=(base.num_frames, 24, 3)), 1.0, axis=0) * jitter_rad
    noise[:, 0] = 0.0
    return MotionSequence(axis_angle_to_matrix(noise) @ base.rotations, base.trans_m, base.fps, base.gender,
                          name=f"{base.name}_jitter", source=f"{base.source}+noise")


def stairs_figure(path, seconds: float = 6.0, seed: int = 0, config: PhysicsConfig | None = None) -> dict:
    """The paper's figure on a generated stair climb: optimise ``stairs_up`` and plot its forces.
    Returns how much vertical force each foot gets in and out of its kinematic contact."""
    from poseaug_stream.augment.physics.optimize import optimize_motion
    from poseaug_stream.augment.physics.plot import foot_vertical_forces, plot_forces
    from poseaug_stream.data.procedural import generate_motion

    motion = generate_motion("stairs_up", seconds=seconds, seed=seed)
    result = optimize_motion(motion, config)
    frames = plot_forces(result.motion, path, title=f"Generated stair climb ({motion.name}): reaction forces "
                                                     f"from stage 2")
    mg = result.motion.skeleton().total_mass_kg * GRAVITY_M_S2
    fy = foot_vertical_forces(result.motion.extras["reaction_forces_n"])
    contact = np.asarray(motion.extras["foot_contact"], bool)
    out = {"motion": motion.name, "frames_drawn": frames, "fallback_frames": result.fallback_frames}
    for k, side in enumerate(("left", "right")):
        out[f"{side}_in_contact_mg"] = float(fy[side][contact[:, k]].mean() / mg)
        out[f"{side}_in_air_mg"] = float(fy[side][~contact[:, k]].mean() / mg) if (~contact[:, k]).any() else None
        # Mid-swing: frames at least 0.1 s away from any contact of that foot.
        far = ~np.convolve(contact[:, k].astype(float), np.ones(13), mode="same").astype(bool)
        out[f"{side}_mid_swing_mg"] = float(fy[side][far].mean() / mg) if far.any() else None
    return out


def jitter_acceptance(augmented_dir, originals_dir, config: PhysicsConfig | None = None, workers: int = 2) -> dict:
    """Jitter of the original, VAE-only and optimised motion (frame-weighted, 100 m/s^3) over
    ``<augmented_dir>/<stem>_aug<k>.npz`` (stage 1 output, ``--no-physics``) and their sources
    ``<originals_dir>/<stem>.npz``, plus the mean joint-position error to the source (cm)."""
    from pathlib import Path

    from poseaug_stream.augment.physics.executors import optimize_sequences
    from poseaug_stream.augment.physics.optimize import motion_jitter
    from poseaug_stream.data.motion import load_motion

    files = sorted(Path(augmented_dir).glob("*_aug*.npz"))
    if not files:
        raise FileNotFoundError(f"no *_aug*.npz in {augmented_dir}")
    augs = [load_motion(f) for f in files]
    origs = [load_motion(Path(originals_dir) / f"{f.stem.rsplit('_aug', 1)[0]}.npz") for f in files]
    t0 = time.perf_counter()
    opts = optimize_sequences(augs, config, executor="process", workers=workers)
    wall = time.perf_counter() - t0
    n = sum(a.num_frames for a in augs)
    tot = dict.fromkeys(("orig", "vae", "opt", "e_vae", "e_opt", "support"), 0.0)
    for o, a, p in zip(origs, augs, opts):
        w = a.num_frames / n
        po, pa, pp = o.forward_kinematics()[1], a.forward_kinematics()[1], p.forward_kinematics()[1]
        tot["orig"] += w * motion_jitter(o)
        tot["vae"] += w * motion_jitter(a)
        tot["opt"] += w * motion_jitter(p)
        tot["e_vae"] += w * 100.0 * float(np.linalg.norm(pa - po, axis=-1).mean())
        tot["e_opt"] += w * 100.0 * float(np.linalg.norm(pp - po, axis=-1).mean())
        mg = p.skeleton().total_mass_kg * GRAVITY_M_S2
        tot["support"] += w * float(p.extras["reaction_forces_n"][:, :, 1].sum(axis=1).mean() / mg)
    return {"clips": len(files), "frames": n, "jitter_original": tot["orig"], "jitter_vae_only": tot["vae"],
            "jitter_optimised": tot["opt"], "optimised_over_original": tot["opt"] / tot["orig"],
            "vae_over_original": tot["vae"] / tot["orig"], "e_pos_vae_cm": tot["e_vae"],
            "e_pos_optimised_cm": tot["e_opt"],
            "mean_vertical_support_mg": tot["support"],
            "fallback_frames": int(sum(p.extras["physics_fallback"].sum() for p in opts)),
            "wall_s": wall, "workers": workers,
            "augmented_dir": str(augmented_dir), "originals_dir": str(originals_dir)}


def _swing(frames: int, seed: int) -> MotionSequence:
    from poseaug_stream.body.rotations import axis_angle_to_matrix

    rng = np.random.default_rng(seed)
    t = np.arange(frames) / 60.0
    axis = rng.normal(size=(24, 3))
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    angle = rng.uniform(0.05, 0.5, (24, 1)) * np.sin(2 * np.pi * rng.uniform(0.5, 1.5, (24, 1)) * t
                                                      + rng.uniform(0, 2 * np.pi, (24, 1)))
    aa = (angle[..., None] * axis[:, None, :]).transpose(1, 0, 2)
    aa[:, 0] = np.stack([np.zeros(frames), 0.3 * t, np.zeros(frames)], -1)
    trans = np.stack([0.1 * np.sin(t), 0.9 + 0.02 * np.sin(4 * t), 1.2 * t], -1)
    return MotionSequence(axis_angle_to_matrix(aa), trans, 60.0, name="swing", source="bench:swing")


def _timed(motion: MotionSequence, config: PhysicsConfig, implementation: str):
    from poseaug_stream.augment.physics.model import build_body_model
    from poseaug_stream.augment.physics.optimize import optimize_motion

    body = build_body_model(motion.skeleton(), mass_kg=config.body_mass_kg)
    c0, w0 = time.process_time(), time.perf_counter()
    result = optimize_motion(motion, config, body=body, implementation=implementation)
    return result, time.perf_counter() - w0, time.process_time() - c0


def machine_info() -> dict:
    import pinocchio
    import proxsuite
    import scipy

    cpu = cpu_model()
    try:
        import ray

        ray_version = ray.__version__
    except ImportError:
        ray_version = None
    return {"cpu_model": cpu, "cores": os.cpu_count(), "usable_cores": usable_cores(), "platform": platform.platform(),
            "python": platform.python_version(),
            "numpy": np.__version__, "scipy": scipy.__version__, "pinocchio": pinocchio.__version__,
            "proxsuite": proxsuite.__version__, "ray": ray_version,
            "load_average": list(os.getloadavg()) if hasattr(os, "getloadavg") else None}


def run_benchmark(seconds: float = 10.0, seed: int = 0, repeats: int = 1, config: PhysicsConfig | None = None) -> dict:
    """Time both implementations on one jittered motion; best of ``repeats`` for each."""
    config = config or PhysicsConfig()
    motion = benchmark_motion(seconds, seed)
    load_before = os.getloadavg() if hasattr(os, "getloadavg") else None
    best = {}
    results = {}
    for impl in ("ours", "reference"):
        for _ in range(max(repeats, 1)):
            res, wall, cpu = _timed(motion, config, impl)
            if impl not in best or wall < best[impl][0]:
                best[impl] = (wall, cpu)
                results[impl] = res
    n = motion.num_frames
    _, p_ours = results["ours"].motion.forward_kinematics()
    _, p_ref = results["reference"].motion.forward_kinematics()
    f_ours = results["ours"].motion.extras["reaction_forces_n"]
    f_ref = results["reference"].motion.extras["reaction_forces_n"]
    ours_fps, ref_fps = n / best["ours"][0], n / best["reference"][0]
    ours_cpu_fps = n / best["ours"][1]
    load = LoadRecord(load_before[0] if load_before else None, usable_cores(), cpu_share(best["ours"][1], best["ours"][0]))
    goal = judge_goal({"frames_per_s_per_core_min": GOAL_FPS, "met": bool(ours_fps >= GOAL_FPS),
                       # CPU time is steadier under load: whether the code itself is fast enough.
                       "met_by_cpu_time": bool(ours_cpu_fps >= GOAL_FPS)}, load)
    if goal["machine_quiet"] is False:
        log.warning("%s", goal["note"])
    return {
        "benchmark": "physics",
        "goal": goal,
        "ours_fps": ours_fps, "reference_fps": ref_fps, "ratio": ours_fps / ref_fps,
        "ours_cpu_fps": ours_cpu_fps, "reference_cpu_fps": n / best["reference"][1],
        "cpu_ratio": best["reference"][1] / best["ours"][1],
        "frames": n, "motion": motion.name, "repeats": repeats,
        "ours_mean_iterations": results["ours"].mean_iterations,
        "reference_mean_iterations": results["reference"].mean_iterations,
        "ours_fallback_frames": results["ours"].fallback_frames,
        "reference_fallback_frames": results["reference"].fallback_frames,
        "max_joint_position_diff_m": float(np.abs(p_ours - p_ref).max()),
        "max_force_diff_n": float(np.abs(f_ours - f_ref).max()),
        "load_average_before": list(load_before) if load_before else None,
        "machine": machine_info(),
    }


SOLVER_GOAL_FPS = 1500.0   # issue 19: stage 2 per core with the default solver
BASELINE_SOLVER = "proxqp"  # stage 2's solver before DAQP
CAPTURED_CLIP = "dataset-1_walk_normal_001.bvh"
EXACT_EPS = 1e-10


def _solver_versions() -> dict:
    from importlib import metadata

    out = {}
    for pkg in ("daqp", "quadprog", "piqp", "proxsuite"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = None
    return out


def solver_motions(captured_path=None, seconds: float = 10.0, seed: int = 0) -> list[MotionSequence]:
    """The motions of the solver comparison: a captured clip (a dataset-1 BVH through the data
    importers, resampled to 60 Hz) when ``captured_path`` exists, and the generated walk with
    VAE-like joint noise of :func:`benchmark_motion` (the kind of input stage 2 gets after stage 1)."""
    from pathlib import Path

    out = []
    if captured_path is not None and Path(captured_path).is_file():
        from poseaug_stream.data.importers import import_motion

        out.append(import_motion(captured_path, fps=60.0))
    out.append(benchmark_motion(seconds, seed))
    return out


def _per_frame_us(profile: dict, frames: int) -> dict:
    return {k: 1e6 * v / frames for k, v in sorted(profile.items())}


def run_solver_benchmark(motions: list[MotionSequence], repeats: int = 5, solvers=None,
                         config: PhysicsConfig | None = None, today=None) -> dict:
    """Stage 2 with every available QP solver on each motion, in one run: per repetition the
    solvers run one after the other in a rotated order (so none always runs first or last),
    each timed by wall clock and by this process's CPU time; reported are medians over the
    repetitions, the ratio to ProxQP (today's solver) per repetition and its median, one
    profiled run per solver (CPU microseconds per frame in dynamics, assembly, solve,
    recover, loop, reference) and how far each solver's poses and forces are from ProxQP's and
    from the exact solutions (ProxQP to ``EXACT_EPS``).

    ``today``, when given, is a function ``motion -> {"wall_s", "cpu_s", "positions",
    "forces"}`` running stage 2 as the code was before the solver work (the benchmark script
    runs a git checkout of it in a child process); it runs in each repetition's rotation too, and
    every solver gets its CPU-time ratio to it and its distance to its poses and forces."""
    from dataclasses import replace

    from poseaug_stream.augment.physics.config import QP_SOLVERS
    from poseaug_stream.augment.physics.model import build_body_model
    from poseaug_stream.augment.physics.optimize import optimize_motion
    from poseaug_stream.augment.physics.qp_solvers import solver_available

    config = config or PhysicsConfig()
    names = [n for n in (solvers or QP_SOLVERS) if solver_available(n)]
    missing = [n for n in (solvers or QP_SOLVERS) if n not in names]
    for must in (BASELINE_SOLVER, config.qp_solver):
        if must not in names:
            raise ValueError(f"solver {must!r} (baseline or default) must be among the available solvers {names}")
    load_before = list(os.getloadavg()) if hasattr(os, "getloadavg") else None
    per_motion = []
    for motion in motions:
        body = build_body_model(motion.skeleton(), mass_kg=config.body_mass_kg)
        n = motion.num_frames
        walls = {s: [] for s in names}
        cpus = {s: [] for s in names}
        results = {}
        todays = []
        runs = names + (["today"] if today is not None else [])
        for rep in range(max(repeats, 1)):
            order = runs[rep % len(runs):] + runs[:rep % len(runs)]
            for s in order:
                if s == "today":
                    todays.append(today(motion))
                    continue
                c0, w0 = time.process_time(), time.perf_counter()
                res = optimize_motion(motion, replace(config, qp_solver=s), body=body)
                walls[s].append(time.perf_counter() - w0)
                cpus[s].append(time.process_time() - c0)
                results.setdefault(s, res)
        base = results[BASELINE_SOLVER]
        p_base = base.motion.forward_kinematics()[1]
        f_base = base.motion.extras["reaction_forces_n"]
        # ProxQP to 1e-10 (x in m g): the exact solutions, to tell a solver's error from ProxQP's.
        exact = optimize_motion(motion, replace(config, qp_solver="proxqp", eps_abs=EXACT_EPS), body=body)
        p_exact, f_exact = exact.motion.forward_kinematics()[1], exact.motion.extras["reaction_forces_n"]
        rows = {}
        for s in names:
            prof: dict[str, float] = {}
            optimize_motion(motion, replace(config, qp_solver=s), body=body, profile=prof)
            r = results[s]
            ratios_cpu = [b / c for b, c in zip(cpus[BASELINE_SOLVER], cpus[s])]
            ratios_wall = [b / c for b, c in zip(walls[BASELINE_SOLVER], walls[s])]
            rows[s] = {
                "frames_per_s": n / float(np.median(walls[s])),
                "cpu_frames_per_s": n / float(np.median(cpus[s])),
                "ratio_vs_proxqp": float(np.median(ratios_wall)),
                "cpu_ratio_vs_proxqp": float(np.median(ratios_cpu)),
                "cpu_ratio_vs_proxqp_range": [float(min(ratios_cpu)), float(max(ratios_cpu))],
                "mean_iterations": r.mean_iterations, "fallback_frames": r.fallback_frames,
                "solver_retries": r.solver_retries,
                "max_joint_position_diff_m": float(np.abs(r.motion.forward_kinematics()[1] - p_base).max()),
                "max_force_diff_n": float(np.abs(r.motion.extras["reaction_forces_n"] - f_base).max()),
                "max_joint_position_diff_vs_exact_m": float(np.abs(r.motion.forward_kinematics()[1] - p_exact).max()),
                "max_force_diff_vs_exact_n": float(np.abs(r.motion.extras["reaction_forces_n"] - f_exact).max()),
                "profile_cpu_us_per_frame": _per_frame_us(prof, n),
            }
            if todays:
                t_cpu = [t["cpu_s"] for t in todays]
                rows[s]["cpu_ratio_vs_today"] = float(np.median([b / c for b, c in zip(t_cpu, cpus[s])]))
                rows[s]["cpu_ratio_vs_today_range"] = [float(min(b / c for b, c in zip(t_cpu, cpus[s]))),
                                                       float(max(b / c for b, c in zip(t_cpu, cpus[s])))]
                rows[s]["max_joint_position_diff_vs_today_m"] = float(
                    np.abs(r.motion.forward_kinematics()[1] - todays[0]["positions"]).max())
                rows[s]["max_force_diff_vs_today_n"] = float(
                    np.abs(r.motion.extras["reaction_forces_n"] - todays[0]["forces"]).max())
        entry = {"motion": motion.name, "source": motion.source, "frames": n, "solvers": rows,
                 "exact_fallback_frames": exact.fallback_frames}
        if todays:
            entry["today"] = {"frames_per_s": n / float(np.median([t["wall_s"] for t in todays])),
                              "cpu_frames_per_s": n / float(np.median([t["cpu_s"] for t in todays])),
                              "max_force_diff_vs_exact_n": float(np.abs(todays[0]["forces"] - f_exact).max()),
                              "max_joint_position_diff_vs_exact_m": float(
                                  np.abs(todays[0]["positions"] - p_exact).max())}
        per_motion.append(entry)
    default = config.qp_solver
    worst = min(m["solvers"][default]["cpu_frames_per_s"] for m in per_motion)
    ratio = min(m["solvers"][default].get("cpu_ratio_vs_today", m["solvers"][default]["cpu_ratio_vs_proxqp"])
                for m in per_motion)
    # CPU share of the default solver's runs on the last motion: how much of a core it got.
    load = LoadRecord(load_before[0] if load_before else None, usable_cores(),
                      cpu_share(float(np.median(cpus[default])), float(np.median(walls[default]))))
    goal = judge_goal({"frames_per_s_per_core_min": SOLVER_GOAL_FPS, "met": bool(worst >= SOLVER_GOAL_FPS),
                       "solver": default, "worst_cpu_frames_per_s": worst, "worst_cpu_ratio_vs_proxqp": ratio}, load)
    if goal["machine_quiet"] is False:
        log.warning("%s", goal["note"])
    return {"benchmark": "physics_qp_solvers", "default_solver": default, "baseline_solver": BASELINE_SOLVER,
            "solvers": names, "solvers_missing": missing, "repeats": repeats, "motions": per_motion, "goal": goal,
            "load_average_before": load_before,
            "load_average_after": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
            "machine": {**machine_info(), **_solver_versions()}}
