"""Augmentation (stage 1 + stage 2) sharded over worker processes or Ray actors.

A shard is one generation group of :func:`~poseaug_stream.augment.files.augment_clips` (the clips
of one vectorised pass, bounded by ``GenerationConfig.max_rows``). Generation seeds its random
generator once per pass and draws for the whole batch, so a clip's copies depend on the other
clips of its pass: sharding at the group granularity keeps every copy what one process makes,
whatever the number of workers (bitwise on one torch thread per worker).

Each worker holds the model once (process: given to the pool's initializer; Ray: one actor per
worker, the model put in the object store once) and runs, per shard: stage 1 on the group, the
fidelity/diversity metrics, then stage 2 (:func:`~poseaug_stream.augment.physics.executors.optimize_one`)
on each copy, writing each copy atomically as it is finished. The driver only dispatches shards,
keeps a progress bar and gathers the reports, in shard order (so the combined metrics do not
depend on which shard finished first). With Ray on a cluster, the output folder must be one
every node sees (a shared file system).

A clip whose stage 2 fails keeps its stage-1 copy on disk (as the local path does) and is listed
in the physics report's ``errors``; a group whose stage 1 fails lists its clips in ``failed``.
Copies left without stage 2 by an earlier run are optimised first, in the same executor.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from pathlib import Path

from poseaug_stream.augment.files import ClipOutputs, SourceClip, measure_copies, output_paths
from poseaug_stream.augment.generate import GenerationConfig, augment_motions
from poseaug_stream.augment.metrics import FidelityDiversity
from poseaug_stream.augment.physics.config import PhysicsConfig
from poseaug_stream.augment.physics.executors import (
    STOP_GRACE_S, BatchReport, SequenceReport, _default_workers, optimize_files, optimize_one, ray_session,
)
from poseaug_stream.augment.vae import MotionVAE
from poseaug_stream.data.motion import MotionSequence, save_motion
from poseaug_stream.utils import worker_pool

log = logging.getLogger(__name__)

EXECUTORS = ("process", "ray")


@dataclass(frozen=True)
class ShardSetup:
    """What every worker holds for the whole run (sent once per worker, not once per shard)."""

    model: MotionVAE
    fps: float
    out_dir: Path
    config: GenerationConfig
    physics: PhysicsConfig | None  # None: stage 1 only


@dataclass
class ClipResult:
    outputs: ClipOutputs
    metrics: FidelityDiversity
    jitter: tuple[int, float, float]  # frames, source jitter, mean copy jitter (100 m/s^3)


@dataclass
class ShardResult:
    index: int
    clips: list[ClipResult] = field(default_factory=list)
    failed: list[tuple[str, str]] = field(default_factory=list)  # (clip, error): stage 1 failed
    physics: list[SequenceReport] = field(default_factory=list)
    physics_failed: list[tuple[str, str]] = field(default_factory=list)  # (copy, error): kept from stage 1
    generation_s: float = 0.0
    generated_frames: int = 0


@dataclass
class ShardsReport:
    """Every shard's results merged, in shard order."""

    clips: list[ClipResult] = field(default_factory=list)
    failed: list[tuple[str, str]] = field(default_factory=list)
    physics: BatchReport | None = None
    generation_s: float = 0.0  # summed over the workers (CPU-side time of stage 1)
    generated_frames: int = 0
    wall_s: float = 0.0


def augment_shard(setup: ShardSetup, index: int, group: list[tuple[SourceClip, MotionSequence]]) -> ShardResult:
    """Stage 1 (and stage 2) of one group, written to ``setup.out_dir`` (the unit of work of a worker)."""
    res = ShardResult(index)
    t0 = time.perf_counter()
    try:
        copies = augment_motions(setup.model, [m for _, m in group], setup.fps, setup.config)
    except Exception as exc:  # noqa: BLE001 - reported per clip; the other shards go on
        log.error("shard %d: stage 1 failed: %s", index, exc)
        res.failed = [(str(clip.path), f"stage 1: {exc}") for clip, _ in group]
        return res
    res.generation_s = time.perf_counter() - t0
    for (clip, motion), cps in zip(group, copies):
        paths = output_paths(setup.out_dir, clip, setup.config.times)
        fd, jit = measure_copies(motion, cps)  # stage 1's copies, as the local path measures them
        for cp, path in zip(cps, paths):
            cp.name = path.stem
            out = cp
            if setup.physics is not None:
                try:
                    out, rep = optimize_one(cp, setup.physics)
                    res.physics.append(rep)
                except Exception as exc:  # noqa: BLE001 - the stage-1 copy is kept, the failure listed
                    log.error("%s: stage 2 failed: %s", path, exc)
                    res.physics_failed.append((str(path), str(exc)))
            save_motion(path, out)
        res.generated_frames += motion.num_frames * setup.config.times
        res.clips.append(ClipResult(ClipOutputs(clip, tuple(paths), motion.num_frames, motion.fps, motion.gender),
                                    fd, jit))
    return res


# -- process workers: the setup arrives once, through the pool's initializer ------------------------
_SETUP: ShardSetup | None = None


def _init_process(setup: ShardSetup) -> None:
    import torch

    global _SETUP
    torch.set_num_threads(1)  # one thread per worker: the workers are the parallelism
    _SETUP = setup


def _process_shard(index: int, group: list) -> ShardResult:
    if _SETUP is None:
        raise RuntimeError("worker not initialised")
    return augment_shard(_SETUP, index, group)


class _ShardActor:
    """One Ray worker: the setup (and so the model) once, then shard after shard."""

    def __init__(self, setup: ShardSetup) -> None:
        _init_process(setup)

    def run(self, index: int, group: list) -> ShardResult:
        return _process_shard(index, group)


def _run_process(setup: ShardSetup, groups: list, workers: int, on_done) -> None:
    # Ctrl-C / SIGTERM: nothing more starts; running shards are stopped (each copy on disk is
    # whole or absent, and a clip counts as done only when all its copies exist).
    def on_result(i: int, result, exc) -> None:
        on_done(ShardResult(i, failed=[(str(c.path), str(exc)) for c, _ in groups[i]]) if exc else result)

    worker_pool.run_unordered(workers, _process_shard, list(enumerate(groups)), on_result, STOP_GRACE_S,
                              initializer=_init_process, initargs=(setup,))


def _run_ray(setup: ShardSetup, groups: list, workers: int, ray_address: str | None, on_done) -> None:
    with ray_session(workers, ray_address) as ray:
        setup_ref = ray.put(setup)
        actor_cls = ray.remote(num_cpus=1, max_restarts=0)(_ShardActor)
        actors = [actor_cls.remote(setup_ref) for _ in range(workers)]
        todo = list(range(len(groups)))[::-1]
        running = {}
        for actor in actors:  # one shard in flight per actor; the next goes to whichever finishes first
            if todo:
                i = todo.pop()
                running[actor.run.remote(i, groups[i])] = (i, actor)
        try:
            while running:
                done, _ = ray.wait(list(running), num_returns=1)
                i, actor = running.pop(done[0])
                try:
                    on_done(ray.get(done[0]))
                except Exception as exc:  # noqa: BLE001 - RayTaskError wraps the worker's error
                    cause = getattr(exc, "cause", None) or exc
                    on_done(ShardResult(i, failed=[(str(c.path), str(cause)) for c, _ in groups[i]]))
                if todo:
                    j = todo.pop()
                    running[actor.run.remote(j, groups[j])] = (j, actor)
        finally:
            for actor in actors:
                ray.kill(actor)


def run_shards(model: MotionVAE, fps: float, groups: list[list[tuple[SourceClip, MotionSequence]]], out_dir: Path,
               config: GenerationConfig, physics: PhysicsConfig | None, executor: str = "process",
               workers: int | None = None, ray_address: str | None = None, unoptimized: list[Path] = (),
               progress: bool = True) -> ShardsReport:
    """Every group through ``workers`` workers of ``executor`` (see the module docstring)."""
    from tqdm import tqdm

    if executor not in EXECUTORS:
        raise ValueError(f"executor must be one of {EXECUTORS}, got {executor!r}")
    t0 = time.perf_counter()
    report = ShardsReport()
    batch = BatchReport()
    if physics is not None and unoptimized:  # copies an interrupted earlier run left without stage 2
        earlier = optimize_files(list(unoptimized), list(unoptimized), physics, executor=executor, workers=workers,
                                 ray_address=ray_address, resume=True, progress=progress)
        batch.sequences += earlier.sequences
        batch.failed += earlier.failed
    results: list[ShardResult] = []
    if groups:
        n = min(workers or _default_workers(), len(groups))
        if workers and n < workers:
            log.warning("%d shards for %d workers: lower --max-rows for finer shards (it changes the copies)",
                        len(groups), workers)
        setup = ShardSetup(model, fps, Path(out_dir), config, physics)
        bar = tqdm(total=sum(m.num_frames for g in groups for _, m in g) * config.times, unit="frame",
                   desc="augment", disable=not progress, smoothing=0.1)

        def done(res: ShardResult) -> None:
            results.append(res)
            bar.update(sum(m.num_frames for _, m in groups[res.index]) * config.times)
            for name, err in res.failed:
                log.error("%s: not augmented: %s", name, err)

        try:
            if executor == "process":
                _run_process(setup, groups, n, done)
            else:
                _run_ray(setup, groups, n, ray_address, done)
        finally:
            bar.close()
    for res in sorted(results, key=lambda r: r.index):
        report.clips += res.clips
        report.failed += res.failed
        report.generation_s += res.generation_s
        report.generated_frames += res.generated_frames
        batch.sequences += res.physics
        batch.failed += res.physics_failed
    report.wall_s = batch.wall_s = time.perf_counter() - t0
    report.physics = batch if physics is not None else None
    return report
