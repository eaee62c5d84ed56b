"""Datasets of procedural motion (:mod:`poseaug_stream.data.procedural`: no third-party data, no licence),
in the dataset folder format.

``generate_dataset(out_dir, minutes, seed)`` plans clips of every generated kind (``mixed``
takes :data:`MIXED_SHARE` of the time, the rest is shared by the named kinds, weighted by
:data:`KIND_WEIGHTS`), each with its own seed, tempo and body height drawn from ``seed``, writes
them as ``sequences/<id>.npz`` and an ``index.json`` that
:func:`poseaug_stream.data.dataset.load_dataset` reads (same format and split rule as ``poseaug
dataset build``: splits by clip, ordered by ``sha256(f"{seed}:{id}")``). The plan is a pure
function of the arguments, so the same call gives the same dataset; clips already on disk from
the same plan are kept.

``write_motion_dataset(out_dir, motions)`` writes any in-memory motions the same way.
"""

from __future__ import annotations

import logging
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np

from poseaug_stream.data.dataset import (
    FORMAT_NAME, INDEX_NAME, SCHEMA_VERSION, SEQUENCE_DIR, SPLITS, BuildConfig, DatasetEntry, DatasetIndex,
    assign_splits, load_dataset,
)
from poseaug_stream.data.motion import MotionSequence, save_motion
from poseaug_stream.errors import InputError
from poseaug_stream.utils.atomic import atomic_write_json

log = logging.getLogger(__name__)

# Share of the total time given to `mixed` (kinds chained with transitions, the closest to free
# movement); the rest goes to the single kinds by these weights (locomotion and in-place actions
# more than the static poses, which are short and repetitive).
MIXED_SHARE = 0.4
KIND_WEIGHTS: dict[str, float] = {
    "walk": 3.0, "run": 1.5, "turn": 2.0, "side_step": 1.0, "squat": 1.0, "jumping_jacks": 1.0,
    "arm_raise": 1.0, "wave": 1.0, "stairs_up": 1.0, "stairs_down": 1.0, "sit_stand": 1.5,
    "stand": 0.5, "tpose": 0.25,
}
CLIP_SECONDS = (20.0, 40.0)  # clip length range: several cycles of every kind, short enough to split finely
SPEED_RANGE = (0.8, 1.25)  # tempo around a typical adult
HEIGHT_RANGE_M = (1.55, 1.90)  # adult statures


@dataclass(frozen=True)
class ClipPlan:
    id: str
    kind: str
    seconds: float
    seed: int
    speed: float
    height_m: float


def plan_clips(minutes: float, seed: int) -> list[ClipPlan]:
    """The clips of a generated dataset of about ``minutes`` minutes (see the module docstring)."""
    if not (minutes > 0):
        raise InputError(None, "minutes", f"must be positive, got {minutes!r}")
    rng = np.random.default_rng([int(seed), 7])
    total = float(minutes) * 60.0
    budget = {"mixed": MIXED_SHARE * total}
    wsum = sum(KIND_WEIGHTS.values())
    budget.update({k: (1.0 - MIXED_SHARE) * total * w / wsum for k, w in KIND_WEIGHTS.items()})
    plans = []
    for kind, seconds in budget.items():
        k, left = 0, seconds
        while left > 1.0:
            length = float(min(left, rng.uniform(*CLIP_SECONDS))) if left > CLIP_SECONDS[0] else left
            plans.append(ClipPlan(f"{kind}_{k:03d}", kind, round(max(length, 2.0), 3), int(rng.integers(0, 2**31 - 1)),
                                  round(float(rng.uniform(*SPEED_RANGE)), 4), round(float(rng.uniform(*HEIGHT_RANGE_M)), 4)))
            left -= length
            k += 1
    return plans


def _entry(sid: str, motion: MotionSequence, source: str) -> dict[str, Any]:
    return {"id": sid, "source": source, "source_size": 0, "source_mtime_ns": 0, "status": "ok", "reason": None,
            "file": f"{SEQUENCE_DIR}/{sid}.npz", "split": None, "frames": motion.num_frames, "fps": motion.fps,
            "duration_s": round(motion.duration_s, 6), "name": motion.name, "gender": motion.gender, "quality": None}


def _write_index(root: Path, config: dict[str, Any], entries: list[dict[str, Any]], seed: int,
                 split: Sequence[float]) -> DatasetIndex:
    splits = assign_splits([e["id"] for e in entries], seed, split)
    for e in entries:
        e["split"] = splits[e["id"]]
    for e in entries:  # the index must load with the dataset module's own entry type
        DatasetEntry(**e)
    rows = sorted(entries, key=lambda e: e["id"])
    atomic_write_json(root / INDEX_NAME, {
        "format": FORMAT_NAME, "schema_version": SCHEMA_VERSION, "config": config,
        "splits": {s: sum(1 for e in rows if e["split"] == s) for s in SPLITS}, "skipped": 0, "entries": rows})
    return load_dataset(root)


def write_motion_dataset(out_dir: str | Path, motions: Iterable[MotionSequence], *, seed: int = 0,
                         split: Sequence[float] = (0.8, 0.1, 0.1)) -> DatasetIndex:
    """Write ``motions`` (ids from their names, made unique) as a dataset folder; returns its index."""
    root = Path(out_dir)
    cfg = BuildConfig(seed=seed, split=tuple(split))
    entries, seen = [], set()
    for i, m in enumerate(motions):
        sid = "".join(c if c.isalnum() or c in "._-" else "_" for c in (m.name or f"clip{i}"))
        while sid in seen:
            sid = f"{sid}_{i}"
        seen.add(sid)
        save_motion(root / SEQUENCE_DIR / f"{sid}.npz", m)
        entries.append(_entry(sid, m, m.source or "memory"))
    if not entries:
        raise InputError(out_dir, None, "no motions to write")
    return _write_index(root, cfg.as_json(), entries, cfg.seed, cfg.split)


def _generate_one(plan: ClipPlan) -> MotionSequence:
    from poseaug_stream.data.procedural import generate_motion

    m = generate_motion(plan.kind, seconds=plan.seconds, seed=plan.seed, speed=plan.speed, height_m=plan.height_m)
    m.name = plan.id
    return m


def generate_dataset(out_dir: str | Path, minutes: float, seed: int = 0, *, split: Sequence[float] = (0.8, 0.1, 0.1),
                     progress: bool = True) -> DatasetIndex:
    """Generate about ``minutes`` minutes of motion of every kind into ``out_dir`` (see the module docstring)."""
    from tqdm import tqdm

    from poseaug_stream.data.motion import load_motion

    root = Path(out_dir)
    plans = plan_clips(minutes, seed)
    cfg = {**BuildConfig(seed=seed, split=tuple(split)).as_json(),
           "generator": {"minutes": float(minutes), "seed": int(seed), "mixed_share": MIXED_SHARE,
                         "kind_weights": KIND_WEIGHTS, "clip_seconds": list(CLIP_SECONDS)}}
    old = None
    if (root / INDEX_NAME).is_file():
        try:
            old = load_dataset(root)
        except InputError:
            old = None
    same = old is not None and old.config == cfg
    entries = []
    for plan in tqdm(plans, desc="generate", unit="clip", disable=not progress):
        path = root / SEQUENCE_DIR / f"{plan.id}.npz"
        source = "generated:" + ",".join(f"{k}={v}" for k, v in asdict(plan).items() if k != "id")
        if same and path.is_file():
            motion = load_motion(path)
        else:
            motion = _generate_one(plan)
            save_motion(path, motion)
        entries.append(_entry(plan.id, motion, source))
    index = _write_index(root, cfg, entries, seed, split)
    log.info("%s: %d generated clips, %.1f min", root, len(entries), index.duration_s() / 60)
    return index
