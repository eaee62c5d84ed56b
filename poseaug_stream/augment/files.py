"""Augmenting motion files on disk: grouping into vectorised passes, resumable outputs, the report.

Each source clip ``<stem>`` becomes ``<out>/<stem>_aug<k>.npz`` for ``k < times`` (our motion
format, :func:`~poseaug_stream.data.motion.save_motion`). A source whose outputs all exist is not
generated again (its copies are read back for the metrics), so an interrupted run continues where
it stopped. Pending clips are taken in groups small enough for one vectorised pass each
(``GenerationConfig.max_rows``); a group is written as soon as it is generated.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from tqdm import tqdm

from poseaug_stream.augment.generate import GenerationConfig, augment_motions, window_bounds
from poseaug_stream.augment.metrics import FidelityDiversity, fidelity_diversity, jitter
from poseaug_stream.augment.vae import MotionVAE
from poseaug_stream.data.motion import MotionSequence, load_motion, save_motion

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

    @property
    def frames_per_s(self) -> float | None:
        """Output frames per second of generation in this run; None when it generated nothing
        (every source was done before)."""
        return self.generated_frames / self.generation_s if self.generated_frames and self.generation_s > 0 else None

    def as_dict(self) -> dict:
        d = self.metrics.as_dict()
        d.update(frames_per_s=self.frames_per_s, generated_frames=self.generated_frames,
                 generation_s=round(self.generation_s, 3), sources=self.sources, skipped=self.skipped,
                 jitter_source_100m_s3=self.jitter_source, jitter_augmented_100m_s3=self.jitter_augmented)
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


def augment_clips(model: MotionVAE, fps: float, clips: list[SourceClip], out_dir: str | Path,
                  config: GenerationConfig = GenerationConfig(),
                  read: Callable[[Path], MotionSequence] = load_motion, progress: bool = True) -> AugmentReport:
    """Augment ``clips`` into ``out_dir`` (resumable) and measure fidelity/diversity and speed."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    metrics: list[FidelityDiversity] = []
    outputs: list[ClipOutputs] = []
    pending: list[tuple[SourceClip, MotionSequence]] = []
    skipped = 0
    jit: list[tuple[int, float, float]] = []  # frames, source jitter, mean copy jitter

    def measure(motion: MotionSequence, copies: list[MotionSequence]) -> None:
        metrics.append(fidelity_diversity(motion, copies))
        jit.append((motion.num_frames, _jitter(motion), sum(_jitter(c) for c in copies) / len(copies)))

    for clip in tqdm(clips, desc="read", unit="clip", disable=not progress, leave=False):
        motion = read(clip.path)
        paths = output_paths(out_dir, clip, config.times)
        if all(p.is_file() for p in paths):
            measure(motion, [load_motion(p) for p in paths])
            outputs.append(ClipOutputs(clip, tuple(paths), motion.num_frames, motion.fps, motion.gender))
            skipped += 1
        else:
            pending.append((clip, motion))
    gen_s, gen_frames = 0.0, 0
    groups = list(_groups(pending, config))
    for group in tqdm(groups, desc="augment", unit="group", disable=not progress or len(groups) < 2):
        t0 = time.perf_counter()
        copies = augment_motions(model, [m for _, m in group], fps, config, progress=progress)
        gen_s += time.perf_counter() - t0
        for (clip, motion), cps in zip(group, copies):
            paths = output_paths(out_dir, clip, config.times)
            for cp, path in zip(cps, paths):
                cp.name = path.stem
                save_motion(path, cp)
            gen_frames += motion.num_frames * config.times
            measure(motion, cps)
            outputs.append(ClipOutputs(clip, tuple(paths), motion.num_frames, motion.fps, motion.gender))
    log.info("augmented %d clips (%d already done) into %s", len(pending), skipped, out_dir)
    n = sum(f for f, _, _ in jit)
    return AugmentReport(FidelityDiversity.combine(metrics), gen_frames, gen_s, len(clips), skipped, outputs,
                         jitter_source=sum(f * a for f, a, _ in jit) / n if n else float("nan"),
                         jitter_augmented=sum(f * b for f, _, b in jit) / n if n else float("nan"))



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
