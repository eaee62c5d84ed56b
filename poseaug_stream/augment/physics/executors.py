"""Stage 2 over many sequences: in-process, in a pool of worker processes, or as Ray tasks.

Each sequence is optimised by the same function (:func:`optimize_one`) whatever runs it, with
single-threaded BLAS (:mod:`.blas`): one sequence per core is the fast layout. Results agree
across executors to floating-point rounding (a few 1e-16 in rotations, 1e-11 N in forces: BLAS
kernels round differently with the memory alignment of their inputs, which differs from one
process to another; the same process repeats itself bit for bit).

* ``"process"`` (default): a pool of ``spawn`` worker processes (:mod:`~poseaug_stream.utils.worker_pool`:
  they ignore Ctrl-C, stop on SIGTERM and never outlive this process).
* ``"ray"``: one Ray task per sequence (``pip install 'poseaug-stream[dist]'``); connects to
  ``ray_address`` (e.g. ``ray://head:10001`` or ``auto``), or uses the running Ray instance, or
  starts a local one (and shuts it down afterwards).
* ``"serial"``: in this process (tests, debugging).

:func:`optimize_files` is the resumable on-disk form: an output that exists and carries
``physics_fallback`` is skipped, outputs are written atomically as each sequence finishes.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable, Sequence

from poseaug_stream.augment.physics.config import PhysicsConfig
from poseaug_stream.data.motion import MotionSequence
from poseaug_stream.errors import InputError, MissingExtraError
from poseaug_stream.utils import worker_pool

log = logging.getLogger(__name__)

EXECUTORS = ("process", "ray", "serial")
STOP_GRACE_S = 5.0  # on a stop, running sequences get this long before their workers are killed


@dataclass
class SequenceReport:
    """How one sequence went (jitter in 100 m/s^3, the paper's unit)."""

    name: str
    frames: int
    fallback_frames: int
    seconds: float
    jitter_in: float
    jitter_out: float
    mean_iterations: float
    skipped: bool = False

    @property
    def frames_per_s(self) -> float:
        return self.frames / self.seconds if self.seconds > 0 else float("nan")


@dataclass
class BatchReport:
    sequences: list[SequenceReport] = field(default_factory=list)
    failed: list[tuple[str, str]] = field(default_factory=list)   # (name, error)
    wall_s: float = 0.0

    def as_dict(self) -> dict:
        done = [s for s in self.sequences if not s.skipped]
        frames = sum(s.frames for s in self.sequences)

        def mean(attr: str) -> float | None:  # None, not NaN: the report is JSON (NaN is not)
            items = [(getattr(s, attr), s.frames) for s in self.sequences if math.isfinite(getattr(s, attr))]
            n = sum(f for _, f in items)
            return sum(v * f for v, f in items) / n if n else None

        return {
            "sequences": len(self.sequences), "skipped": sum(s.skipped for s in self.sequences),
            "failed": len(self.failed), "frames": frames,
            "fallback_frames": sum(s.fallback_frames for s in self.sequences),
            "jitter_in": mean("jitter_in"),
            "jitter_out": mean("jitter_out"),
            # None when this run optimised nothing (every file done before): no speed was measured
            "frames_per_s": (sum(s.frames for s in done) / sum(s.seconds for s in done)
                             if done and sum(s.seconds for s in done) > 0 else None),
            "wall_s": round(self.wall_s, 3),
            "per_sequence": [asdict(s) for s in self.sequences],
            "errors": [{"name": n, "error": e} for n, e in self.failed],
        }


def optimize_one(motion: MotionSequence, config: PhysicsConfig) -> tuple[MotionSequence, SequenceReport]:
    """Stage 2 on one sequence plus its report (the unit of work of every executor)."""
    from poseaug_stream.augment.physics.optimize import motion_jitter, optimize_motion

    result = optimize_motion(motion, config)
    report = SequenceReport(motion.name, motion.num_frames, result.fallback_frames, result.seconds,
                            motion_jitter(motion), motion_jitter(result.motion), result.mean_iterations)
    return result.motion, report


def _optimize_path(src: str, dst: str, config: PhysicsConfig) -> SequenceReport:
    from poseaug_stream.data.motion import load_motion, save_motion

    out, report = optimize_one(load_motion(src), config)
    save_motion(dst, out)
    return report


def _default_workers() -> int:
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1))


def _run(fn: Callable, jobs: Sequence[tuple], executor: str, workers: int | None, ray_address: str | None,
         on_done: Callable[[int, object], None], on_error: Callable[[int, BaseException], None]) -> None:
    """Run ``fn(*job)`` for every job with ``executor``; call ``on_done(i, result)`` or
    ``on_error(i, exc)`` as each finishes (in completion order)."""
    if executor not in EXECUTORS:
        raise ValueError(f"executor must be one of {EXECUTORS}, got {executor!r}")
    if not jobs:
        return
    if executor == "serial":
        for i, job in enumerate(jobs):
            try:
                on_done(i, fn(*job))
            except Exception as exc:  # noqa: BLE001 - reported per sequence by the caller
                on_error(i, exc)
        return
    if executor == "process":
        # Ctrl-C / SIGTERM / a failing callback: nothing more starts, the running sequences (a
        # second or so each; outputs are written whole or not at all) are stopped.
        worker_pool.run_unordered(min(workers or _default_workers(), len(jobs)), fn, jobs,
                                  lambda i, result, exc: on_done(i, result) if exc is None else on_error(i, exc),
                                  STOP_GRACE_S)
        return
    _run_ray(fn, jobs, workers, ray_address, on_done, on_error)


@contextlib.contextmanager
def ray_session(workers: int | None, ray_address: str | None):
    """Ray ready for this process's tasks (yields the ``ray`` module): connects to ``ray_address``,
    or uses the running instance, or starts a local one with ``workers`` CPUs and shuts it down
    on exit."""
    try:
        import ray
    except ImportError as exc:
        raise MissingExtraError("ray", "dist") from exc
    started = False
    if not ray.is_initialized():
        # no dashboard: it is an HTTP server that runs code for whoever reaches it
        kwargs = {"include_dashboard": False, "log_to_driver": False}
        if ray_address:
            kwargs["address"] = ray_address
        else:
            if workers:
                kwargs["num_cpus"] = workers
            # Ray 2.x has no loopback-only mode: its GCS, raylet and workers listen on every
            # interface whatever ray.init is given (measured: _node_ip_address="127.0.0.1" too)
            log.warning("ray: the local Ray instance listens on all network interfaces (Ray cannot bind to "
                        "127.0.0.1); on an untrusted network use --executor process")
        ray.init(**kwargs)
        started = True
    try:
        yield ray
    finally:
        if started:
            ray.shutdown()


def _run_ray(fn, jobs, workers, ray_address, on_done, on_error) -> None:
    with ray_session(workers, ray_address) as ray:
        task = ray.remote(num_cpus=1, max_retries=0)(fn)
        refs = {task.remote(*job): i for i, job in enumerate(jobs)}
        pending = list(refs)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                try:
                    on_done(refs[ref], ray.get(ref))
                except Exception as exc:  # noqa: BLE001 - RayTaskError wraps the worker's error
                    on_error(refs[ref], getattr(exc, "cause", None) or exc)


def _progress_bar(total: int, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, unit="frame", desc="physics", disable=not enabled, smoothing=0.1)


def optimize_sequences(motions: Sequence[MotionSequence], config: PhysicsConfig | None = None,
                       executor: str = "process", workers: int | None = None, ray_address: str | None = None,
                       progress: bool = False) -> list[MotionSequence]:
    """Stage 2 on every motion (order kept). Raises the first sequence's error, if any, after
    the others finished. ``workers``: processes (default: the usable cores), or the CPUs of a
    local Ray instance it starts."""
    config = config or PhysicsConfig()
    out: list[MotionSequence | None] = [None] * len(motions)
    errors: list[tuple[int, BaseException]] = []
    bar = _progress_bar(sum(m.num_frames for m in motions), progress)

    def done(i, res):
        out[i] = res[0]
        bar.update(motions[i].num_frames)

    def failed(i, exc):
        errors.append((i, exc))
        bar.update(motions[i].num_frames)

    try:
        _run(optimize_one, [(m, config) for m in motions], executor, workers, ray_address, done, failed)
    finally:
        bar.close()
    if errors:
        i, exc = min(errors, key=lambda e: e[0])
        raise exc
    return out  # type: ignore[return-value]


def is_optimized(path: Path) -> bool:
    """True when ``path`` is a readable motion file that stage 2 already wrote."""
    from poseaug_stream.data.motion import load_motion

    try:
        return "physics_fallback" in load_motion(path).extras
    except InputError:
        return False


def optimize_files(inputs: Sequence[Path], outputs: Sequence[Path], config: PhysicsConfig | None = None,
                   executor: str = "process", workers: int | None = None, ray_address: str | None = None,
                   resume: bool = True, progress: bool = True) -> BatchReport:
    """Stage 2 from motion files to motion files (``outputs[i]`` may be ``inputs[i]``: in place).

    Resumable per sequence: with ``resume``, an output that already carries stage 2's extras is
    skipped (and reported from its file). A sequence that fails is logged and listed in the
    report's ``failed``; the others go on.
    """
    from poseaug_stream.augment.physics.optimize import motion_jitter
    from poseaug_stream.data.motion import load_motion

    if len(inputs) != len(outputs):
        raise ValueError("inputs and outputs must have the same length")
    config = config or PhysicsConfig()
    report = BatchReport()
    t0 = time.perf_counter()
    todo = []
    for src, dst in zip(inputs, outputs):
        src, dst = Path(src), Path(dst)
        if resume and is_optimized(dst):
            m = load_motion(dst)
            fb = int(m.extras["physics_fallback"].sum())
            report.sequences.append(SequenceReport(m.name or dst.stem, m.num_frames, fb, 0.0, float("nan"),
                                                   motion_jitter(m), float("nan"), skipped=True))
            continue
        todo.append((str(src), str(dst), config))
    frames = []
    for src, _, _ in todo:
        try:
            frames.append(load_motion(src).num_frames)
        except InputError:
            frames.append(0)
    bar = _progress_bar(sum(frames), progress)

    def done(i, rep):
        report.sequences.append(rep)
        bar.update(frames[i])

    def failed(i, exc):
        log.error("%s: stage 2 failed: %s", todo[i][0], exc)
        report.failed.append((todo[i][0], str(exc)))
        bar.update(frames[i])

    try:
        _run(_optimize_path, todo, executor, workers, ray_address, done, failed)
    finally:
        bar.close()
    report.wall_s = time.perf_counter() - t0
    return report
