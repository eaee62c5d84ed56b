"""From arms to runs: the variants (arm x augmentation factor), their training sets and settings.

A *variant* is one training set: NoAug and Jitter have one each; a PoseAugment arm one per
factor ``k`` in its ``times`` (the basic set plus ``k`` augmented copies of every basic clip).
Copies are generated once per augmentation source at the largest factor any arm asks of it, and
factor ``k`` takes copies ``0 .. k-1``: the 1x set is inside the 2x set, and so on, so the
factors differ by data only.

An augmentation *source* is (VAE condition, decoder, physics): the kinematic copies of a VAE
with that decoder, either trained on the basic set ("self") or the pretrained ``[prior]`` file
("prior"), and the same copies after stage 2. The no-physics ablation therefore trains on exactly
the copies that physics starts from, and prior and self copies never mix. A source's *tag* names
its folders and units: the decoder for "self" (as before priors existed), ``prior-<decoder>``
for "prior".

Training sets are dataset folders holding only an ``index.json`` (files referenced by relative
path): the basic ``train`` clips and copies in the ``train`` split, the basic ``val`` clips as
``val`` (never augmented; TransPose picks its best epoch on them).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from poseaug_stream.study.config import ArmConfig, ExperimentConfig
from poseaug_stream.data.dataset import FORMAT_NAME, INDEX_NAME, SCHEMA_VERSION, SPLITS, DatasetIndex, load_dataset
from poseaug_stream.errors import PoseaugError
from poseaug_stream.utils.atomic import atomic_write_json


class StudyError(PoseaugError):
    """A stage of the study could not produce what a later one needs."""


@dataclass(frozen=True)
class Source:
    """Where augmented copies come from: a VAE (``vae`` condition, ``decoder``), with or without stage 2."""

    decoder: str
    physics: bool
    vae: str = "self"

    @property
    def tag(self) -> str:
        """The generator's name in unit keys and folders: ``poseaugment``, ``prior-poseaugment``."""
        return source_tag(self.vae, self.decoder)

    @property
    def key(self) -> str:
        return f"{self.tag}-{'physics' if self.physics else 'kinematic'}"


def source_tag(vae: str, decoder: str) -> str:
    """See :attr:`Source.tag`."""
    return decoder if vae == "self" else f"{vae}-{decoder}"


def parse_source_tag(tag: str) -> tuple[str, str]:
    """``"prior-mvae"`` -> ``("prior", "mvae")``, ``"poseaugment"`` -> ``("self", "poseaugment")``."""
    vae, _, decoder = tag.partition("-")
    return (vae, decoder) if decoder and vae != "self" else ("self", tag)


@dataclass(frozen=True)
class Variant:
    """One training set of one arm (``factor`` 0: no copies)."""

    arm: ArmConfig
    factor: int

    @property
    def key(self) -> str:
        return self.arm.slug if self.factor == 0 else f"{self.arm.slug}-{self.factor}x"

    @property
    def label(self) -> str:
        return self.arm.name if self.factor == 0 else f"{self.arm.name} {self.factor}x"

    @property
    def source(self) -> Source | None:
        if self.arm.kind != "poseaug":
            return None
        return Source(self.arm.decoder, self.arm.physics, self.arm.vae)


def plan_variants(config: ExperimentConfig) -> list[Variant]:
    """Every variant, baseline first, then in the config's arm order and by factor."""
    arms = [config.baseline] + [a for a in config.arms if a != config.baseline]
    return [Variant(a, f) for a in arms for f in a.factors]


def decoder_times(config: ExperimentConfig) -> dict[str, int]:
    """The copies to generate per generator (:attr:`Source.tag`): the largest factor any arm takes from it."""
    out: dict[str, int] = {}
    for v in plan_variants(config):
        if v.source is not None:
            out[v.source.tag] = max(out.get(v.source.tag, 0), v.factor)
    return out


def physics_decoders(config: ExperimentConfig) -> list[str]:
    """The generators (tags) whose copies go through stage 2 (some arm uses them with physics)."""
    return sorted({v.source.tag for v in plan_variants(config) if v.source is not None and v.source.physics})


def copy_path(copies_dir: Path, clip: Path, k: int) -> Path:
    """Copy ``k`` of basic clip ``clip`` (the naming of :mod:`poseaug_stream.augment.files`)."""
    return copies_dir / f"{clip.stem}_aug{k}.npz"


@dataclass(frozen=True)
class TrainSet:
    """A written training set: its folder and what is in it."""

    root: Path
    train_clips: int
    train_frames: int
    copies: int
    copy_frames: int

    def as_json(self) -> dict[str, Any]:
        return {"root": str(self.root), "train_clips": self.train_clips, "train_frames": self.train_frames,
                "copies": self.copies, "copy_frames": self.copy_frames,
                "train_minutes": round(self.train_frames / 3600.0, 3)}


def build_trainset(variant: Variant, basic: DatasetIndex, copies_dir: Path | None, out_dir: str | Path) -> TrainSet:
    """Write the training set of ``variant`` (an ``index.json`` in ``out_dir``).

    ``copies_dir`` holds ``<clip>_aug<k>.npz`` for every basic train clip and ``k < factor``
    (required when ``variant.factor > 0``).
    """
    out_dir = Path(out_dir)
    rows: list[dict[str, Any]] = []

    def row(entry_id: str, path: Path, split: str, frames: int, fps: float, name: str, gender: str | None,
            source: str) -> dict[str, Any]:
        return {"id": entry_id, "source": source, "source_size": 0, "source_mtime_ns": 0, "status": "ok",
                "reason": None, "file": os.path.relpath(path, out_dir), "split": split, "frames": frames, "fps": fps,
                "duration_s": round(frames / fps, 6), "name": name, "gender": gender, "quality": None}

    copies = copy_frames = 0
    for split in ("train", "val"):
        for e in basic.ok:
            if e.split != split or not e.file:
                continue
            path = basic.root / e.file
            rows.append(row(e.id, path, split, int(e.frames or 0), float(e.fps or 60.0), e.name or e.id, e.gender,
                            e.source))
            if split != "train" or variant.factor == 0:
                continue
            if copies_dir is None:
                raise StudyError(f"{variant.label}: no augmented copies given")
            for k in range(variant.factor):
                cp = copy_path(copies_dir, path, k)
                if not cp.is_file():
                    raise StudyError(f"{variant.label}: missing augmented copy {cp}")
                rows.append(row(f"{e.id}_aug{k}", cp, "train", int(e.frames or 0), float(e.fps or 60.0), cp.stem,
                                e.gender, str(path)))
                copies += 1
                copy_frames += int(e.frames or 0)
    rows.sort(key=lambda r: r["id"])
    info = {"variant": variant.key, "arm": variant.arm.name, "factor": variant.factor,
            "copies_dir": None if copies_dir is None else str(copies_dir), "basic": str(basic.root)}
    atomic_write_json(out_dir / INDEX_NAME, {
        "format": FORMAT_NAME, "schema_version": SCHEMA_VERSION, "config": {"study_trainset": info},
        "splits": {s: sum(1 for r in rows if r["split"] == s) for s in SPLITS}, "skipped": 0, "entries": rows})
    index = load_dataset(out_dir)
    train = [e for e in index.ok if e.split == "train"]
    return TrainSet(out_dir, len(train), int(sum(e.frames or 0 for e in train)), copies, copy_frames)


def run_epochs(config: ExperimentConfig, basic_frames: int, train_frames: int) -> int:
    """Epochs of one run under the study's budget (see ``ExperimentConfig.budget``)."""
    epochs = config.transpose.epochs
    if config.budget == "updates" and train_frames > 0:
        epochs = max(1, round(epochs * basic_frames / train_frames))
    return int(epochs)


def mocap_config(config: ExperimentConfig, variant: Variant, seed: int, basic_frames: int, train_frames: int):
    """The TransPose :class:`~poseaug_stream.mocap.train.TrainConfig` of one run."""
    return replace(config.transpose, seed=int(seed), jitter=float(variant.arm.sigma),
                   epochs=run_epochs(config, basic_frames, train_frames), threads=config.study.threads,
                   imu_noise=config.imu_noise(variant.arm))


def measure_copies(clips: list[Path], copies_dir: Path, times: int) -> dict[str, float]:
    """Fidelity/diversity (:mod:`poseaug_stream.augment.metrics`) and jitter of ``times`` copies of
    each clip in ``copies_dir`` against the clips (frame-weighted means over the clips)."""
    from poseaug_stream.augment.metrics import FidelityDiversity, fidelity_diversity, jitter
    from poseaug_stream.data.motion import load_motion

    items, jit = [], []
    for clip in clips:
        motion = load_motion(clip)
        copies = [load_motion(copy_path(copies_dir, clip, k)) for k in range(times)]
        items.append(fidelity_diversity(motion, copies))
        j = sum(jitter(c.forward_kinematics()[1], c.fps) for c in copies) / len(copies)
        jit.append((motion.num_frames, jitter(motion.forward_kinematics()[1], motion.fps), j))
    n = sum(f for f, _, _ in jit)
    out = FidelityDiversity.combine(items).as_dict()
    out["source_frames"] = out.pop("frames")
    out["jitter_source_100m_s3"] = sum(f * a for f, a, _ in jit) / n if n else float("nan")
    out["jitter_copies_100m_s3"] = sum(f * b for f, _, b in jit) / n if n else float("nan")
    return out
