"""Augmenting motion files on disk: grouping into vectorised passes, resumable outputs, the report.

Each source clip ``<stem>`` becomes ``<out>/<stem>_aug<k>.npz`` for ``k < times`` (our motion
format, :func:`~poseaug_stream.data.motion.save_motion`). A source whose outputs all exist is not
generated again (its copies are read back for the metrics), so an interrupted run continues where
it stopped. Pending clips are taken in groups small enough for one vectorised pass each
(``GenerationConfig.max_rows``); a group is written as soon as it is generated. The groups are
also the shards that ``executor="process"|"ray"`` hands to workers running both stages
(:mod:`~poseaug_stream.augment.scaleout`). A clip that cannot be read is reported and skipped.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Callable

from tqdm import tqdm

from poseaug_stream.augment.generate import GenerationConfig, augment_motions, window_bounds
from poseaug_stream.augment.metrics import FidelityDiversity, fidelity_diversity, jitter
from poseaug_stream.augment.vae import MotionVAE
from poseaug_stream.data.motion import MotionSequence, load_motion, save_motion

if TYPE_CHECKING:
    from poseaug_stream.augment.physics.config import PhysicsConfig
    from poseaug_stream.augment.physics.executors import BatchReport

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class SourceClip:
    """One clip to augment: where it is, how to read it, and its dataset split (if any)."""

    path: Path
    split: str | None = None
    stem: str = ""

    @property
    def name(self) -> str:
        return self.stem or self.path.stem


def output_paths(out_dir: Path, clip: SourceClip, times: int) -> list[Path]:
    return [out_dir / f"{clip.name}_aug{k}.npz" for k in range(times)]


@dataclass(frozen=True)
class ClipOutputs:
    """The copies written for one source clip."""

    clip: SourceClip
    paths: tuple[Path, ...]
    frames: int
    fps: float
    gender: str


@dataclass
class AugmentReport:
    """What a run did: metrics over every clip, speed over the clips generated in this run."""

    metrics: FidelityDiversity
    generated_frames: int  # output frames generated in this run (copies x source frames)
    generation_s: float  # wall time inside the vectorised generation only
    sources: int
    skipped: int  # sources whose outputs already existed
    outputs: list[ClipOutputs] = field(default_factory=list)
    jitter_source: float = float("nan")  # frame-weighted mean jitter of the sources, 100 m/s^3
    jitter_augmented: float = float("nan")  # the same over the copies
    failed: list[tuple[str, str]] = field(default_factory=list)  # (clip, error): not augmented in this run
    physics: "BatchReport | None" = None  # stage 2, when the shards ran it (executor process/ray)

    @property
    def frames_per_s(self) -> float | None:
        """Output frames per second of generation in this run; None when it generated nothing
        (every source was done before)."""
        return self.generated_frames / self.generation_s if self.generated_frames and self.generation_s > 0 else None

    def as_dict(self) -> dict:
        d = self.metrics.as_dict()
        d.update(frames_per_s=self.frames_per_s, generated_frames=self.generated_frames,
                 generation_s=round(self.generation_s, 3), sources=self.sources, skipped=self.skipped,
                 jitter_source_100m_s3=self.jitter_source, jitter_augmented_100m_s3=self.jitter_augmented,
                 failed=len(self.failed), errors=[{"clip": c, "error": e} for c, e in self.failed])
        return d


def _jitter(motion: MotionSequence) -> float:
    return jitter(motion.forward_kinematics()[1], motion.fps)


def _groups(clips: list[tuple[SourceClip, MotionSequence]], config: GenerationConfig):
    """Split clips into groups whose decoder rows fit ``config.max_rows``."""
    per_window = config.times * config.candidates
    group, rows = [], 0
    for item in clips:
        r = len(window_bounds(item[1].num_frames, config.window)) * per_window
        if group and rows + r > config.max_rows:
            yield group
            group, rows = [], 0
        group.append(item)
        rows += r
    if group:
        yield group


@dataclass
class _Collected:
    """The read phase of a run: what is done already (measured from its files) and what is pending."""

    pending: list[tuple[SourceClip, MotionSequence]] = field(default_factory=list)
    outputs: list[ClipOutputs] = field(default_factory=list)
    metrics: list[FidelityDiversity] = field(default_factory=list)
    jitter: list[tuple[int, float, float]] = field(default_factory=list)  # frames, source jitter, mean copy jitter
    failed: list[tuple[str, str]] = field(default_factory=list)  # (clip, error)
    skipped: int = 0
    unoptimized: list[Path] = field(default_factory=list)  # copies on disk that stage 2 has not written


def measure_copies(motion: MotionSequence, copies: list[MotionSequence]) -> tuple[FidelityDiversity, tuple]:
    """Fidelity/diversity of ``copies`` against ``motion`` and (frames, source jitter, mean copy jitter)."""
    return (fidelity_diversity(motion, copies),
            (motion.num_frames, _jitter(motion), sum(_jitter(c) for c in copies) / len(copies)))


def _collect(clips: list[SourceClip], out_dir: Path, fps: float, config: GenerationConfig,
             read: Callable[[Path], MotionSequence], progress: bool, keep_going: bool) -> _Collected:
    from poseaug_stream.errors import InputError, PoseaugError

    c = _Collected()
    for clip in tqdm(clips, desc="read", unit="clip", disable=not progress, leave=False):
        try:
            motion = read(clip.path)
            if abs(motion.fps - fps) > 1e-6:
                raise InputError(clip.path, "fps", f"is {motion.fps:g} Hz but the VAE was trained at {fps:g} Hz "
                                 "(resample it first)")
            paths = output_paths(out_dir, clip, config.times)
            if all(p.is_file() for p in paths):
                copies = [load_motion(p) for p in paths]
                fd, jit = measure_copies(motion, copies)
            else:
                c.pending.append((clip, motion))
                continue
        except PoseaugError as exc:  # a bad clip is reported; the others go on
            if not keep_going:
                raise
            log.error("%s: skipped: %s", clip.path, exc)
            c.failed.append((str(clip.path), str(exc)))
            continue
        c.metrics.append(fd)
        c.jitter.append(jit)
        c.unoptimized += [p for p, cp in zip(paths, copies) if "physics_fallback" not in cp.extras]
        c.outputs.append(ClipOutputs(clip, tuple(paths), motion.num_frames, motion.fps, motion.gender))
        c.skipped += 1
    return c


def augment_clips(model: MotionVAE, fps: float, clips: list[SourceClip], out_dir: str | Path,
                  config: GenerationConfig = GenerationConfig(),
                  read: Callable[[Path], MotionSequence] = load_motion, progress: bool = True,
                  executor: str = "local", workers: int | None = None, ray_address: str | None = None,
                  physics: "PhysicsConfig | None" = None, keep_going: bool = False) -> AugmentReport:
    """Augment ``clips`` into ``out_dir`` (resumable) and measure fidelity/diversity and speed.

    ``executor="local"``: stage 1 here, group after group (stage 2 is the caller's, on the files).
    ``"process"`` / ``"ray"``: the groups are shards sent to ``workers`` worker processes or Ray
    actors, each running stage 1 and, with ``physics``, stage 2 on its shard
    (:mod:`~poseaug_stream.augment.scaleout`); the groups and so the copies do not depend on the
    number of workers. ``keep_going``: a clip that cannot be read, or fails, is listed in the
    report's ``failed`` and the others go on; else the first bad read raises, and a failure in a
    shard raises once every shard has finished (what was written is kept either way).
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    c = _collect(clips, out_dir, fps, config, read, progress, keep_going)
    gen_s, gen_frames = 0.0, 0
    groups = list(_groups(c.pending, config))
    physics_report = None
    if executor != "local":
        from poseaug_stream.augment.scaleout import run_shards

        shards = run_shards(model, fps, groups, out_dir, config, physics, executor=executor, workers=workers,
                            ray_address=ray_address, unoptimized=c.unoptimized, progress=progress)
        gen_s, gen_frames, physics_report = shards.generation_s, shards.generated_frames, shards.physics
        for r in shards.clips:
            c.metrics.append(r.metrics)
            c.jitter.append(r.jitter)
            c.outputs.append(r.outputs)
        c.failed += shards.failed
        if shards.failed and not keep_going:
            from poseaug_stream.errors import PoseaugError

            clip, error = shards.failed[0]
            raise PoseaugError(f"{clip}: {error} ({len(shards.failed)} clips failed; the others were written)")
    for group in tqdm(groups if executor == "local" else [], desc="augment", unit="group",
                      disable=not progress or len(groups) < 2):
        t0 = time.perf_counter()
        copies = augment_motions(model, [m for _, m in group], fps, config, progress=progress)
        gen_s += time.perf_counter() - t0
        for (clip, motion), cps in zip(group, copies):
            paths = output_paths(out_dir, clip, config.times)
            for cp, path in zip(cps, paths):
                cp.name = path.stem
                save_motion(path, cp)
            gen_frames += motion.num_frames * config.times
            fd, jit = measure_copies(motion, cps)
            c.metrics.append(fd)
            c.jitter.append(jit)
            c.outputs.append(ClipOutputs(clip, tuple(paths), motion.num_frames, motion.fps, motion.gender))
    log.info("augmented %d clips (%d already done, %d failed) into %s", len(c.pending), c.skipped, len(c.failed),
             out_dir)
    n = sum(f for f, _, _ in c.jitter)
    return AugmentReport(FidelityDiversity.combine(c.metrics), gen_frames, gen_s, len(clips), c.skipped, c.outputs,
                         jitter_source=sum(f * a for f, a, _ in c.jitter) / n if n else float("nan"),
                         jitter_augmented=sum(f * b for f, _, b in c.jitter) / n if n else float("nan"),
                         failed=c.failed, physics=physics_report)


def write_augmented_index(out_dir: str | Path, outputs: list[ClipOutputs], info: dict) -> Path:
    """``out_dir/index.json`` in the format of :mod:`poseaug_stream.data.dataset`, so
    ``load_dataset(out_dir).files(split)`` lists the copies; each copy keeps its source's split.

    Entries' ``source`` is the source clip (size and mtime are the source's); ``config`` records
    how the copies were made (``info``) instead of a dataset build config.
    """
    from dataclasses import asdict

    from poseaug_stream.data.dataset import FORMAT_NAME, INDEX_NAME, SCHEMA_VERSION, SPLITS, DatasetEntry
    from poseaug_stream.utils.atomic import atomic_write_json

    out_dir = Path(out_dir)
    rows = []
    for o in outputs:
        st = o.clip.path.stat()
        for p in o.paths:
            rows.append(asdict(DatasetEntry(
                id=p.stem, source=str(o.clip.path), source_size=st.st_size, source_mtime_ns=st.st_mtime_ns,
                status="ok", file=str(p.relative_to(out_dir)), split=o.clip.split, frames=o.frames, fps=o.fps,
                duration_s=round(o.frames / o.fps, 6), name=p.stem, gender=o.gender)))
    rows.sort(key=lambda r: r["id"])
    index = {"format": FORMAT_NAME, "schema_version": SCHEMA_VERSION, "config": {"augmented": info},
             "splits": {s: sum(1 for r in rows if r["split"] == s) for s in SPLITS}, "skipped": 0, "entries": rows}
    path = out_dir / INDEX_NAME
    atomic_write_json(path, index)
    return path
