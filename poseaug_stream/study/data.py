"""The study's data: the basic (training) set, its validation set and the fixed test set.

Whatever the source, the result is one dataset folder (``index.json`` in the format of
:mod:`poseaug_stream.data.dataset`) whose ``train`` split is the basic set, ``val`` the
validation set (model selection of TransPose, validation of the VAE) and ``test`` the test set.

* ``bandai``: the selected BVH clips are imported once (:func:`~poseaug_stream.data.dataset.build_dataset`,
  60 Hz, resumable) into ``<cache>/build``; ``<cache>/study/index.json`` then lists the same
  sequence files with the splits given by their *style* (the basic set is a few styles of a few
  contents; the test set other styles of the same contents). Clip names are
  ``dataset-1_{content}_{style}_{id}``; contents and styles hold ``-`` but never ``_``.
* ``generated``: :func:`~poseaug_stream.data.procedural_dataset.generate_dataset` with its split by clip.
* ``dataset``: an existing dataset folder, used as it is.
"""

from __future__ import annotations

import logging
import os
from dataclasses import asdict
from pathlib import Path
from typing import Any

from poseaug_stream.study.config import DataSettings
from poseaug_stream.data.dataset import (
    FORMAT_NAME, INDEX_NAME, SCHEMA_VERSION, SPLITS, BuildConfig, DatasetIndex, build_dataset, load_dataset,
)
from poseaug_stream.errors import InputError
from poseaug_stream.utils.atomic import atomic_write_json

log = logging.getLogger(__name__)

BANDAI_PREFIX = "dataset-1"


def parse_bandai_name(stem: str) -> tuple[str, str, str] | None:
    """``"dataset-1_walk-back_not-confident_001"`` -> ``("walk-back", "not-confident", "001")``."""
    parts = stem.split("_")
    if len(parts) != 4 or parts[0] != BANDAI_PREFIX:
        return None
    return parts[1], parts[2], parts[3]


def select_bandai_clips(settings: DataSettings, source: str = "data") -> dict[str, list[Path]]:
    """The BVH files of each split (``train``/``val``/``test``) chosen by content and style."""
    root = Path(settings.bandai_dir)
    if not root.is_dir():
        raise InputError(root, f"{source}.bandai_dir", "no such folder (the Bandai Namco ds1 BVH clips)")
    clips = {}
    for path in sorted(root.glob(f"{BANDAI_PREFIX}_*.bvh")):
        parsed = parse_bandai_name(path.stem)
        if parsed is not None:
            clips[path] = parsed
    contents = sorted({c for c, _, _ in clips.values()})
    styles = sorted({s for _, s, _ in clips.values()})
    missing = [c for c in settings.contents if c not in contents]
    if missing:
        raise InputError(root, f"{source}.contents", f"no clips of {missing} (contents there: {', '.join(contents)})")
    named = settings.train_styles + settings.val_styles + settings.test_styles
    unknown = [s for s in named if s not in styles]
    if unknown:
        raise InputError(root, f"{source}.*_styles", f"no clips of styles {unknown} (styles there: {', '.join(styles)})")
    test_styles = set(settings.test_styles) or (set(styles) - set(settings.train_styles) - set(settings.val_styles))
    split_of = {**{s: "test" for s in test_styles}, **{s: "val" for s in settings.val_styles},
                **{s: "train" for s in settings.train_styles}}
    out: dict[str, list[Path]] = {s: [] for s in SPLITS}
    for path, (content, style, _) in clips.items():
        if content in settings.contents and style in split_of:
            out[split_of[style]].append(path)
    for split in ("train", "test"):
        if not out[split]:
            raise InputError(root, f"{source}.contents", f"the selection leaves the {split} split empty")
    return out


def _write_index(root: Path, config: dict[str, Any], rows: list[dict[str, Any]]) -> DatasetIndex:
    rows = sorted(rows, key=lambda r: r["id"])
    atomic_write_json(root / INDEX_NAME, {
        "format": FORMAT_NAME, "schema_version": SCHEMA_VERSION, "config": config,
        "splits": {s: sum(1 for r in rows if r["split"] == s) for s in SPLITS}, "skipped": 0, "entries": rows})
    return load_dataset(root)


def _bandai(settings: DataSettings, cache: Path, progress: bool) -> tuple[DatasetIndex, dict[str, Any]]:
    chosen = select_bandai_clips(settings)
    files = [p for split in SPLITS for p in chosen[split]]
    built = build_dataset(files, cache / "build", BuildConfig(fps=60.0), workers=settings.workers, progress=progress)
    split_of = {str(p.resolve()): split for split in SPLITS for p in chosen[split]}
    study_root = cache / "study"
    rows = []
    for entry in built.ok:
        split = split_of.get(str(Path(entry.source).resolve()))
        if split is None:
            continue
        row = asdict(entry)
        row["split"] = split
        row["file"] = os.path.relpath(built.root / entry.file, study_root)
        rows.append(row)
    bad = [{"source": e.source, "status": e.status, "reason": e.reason} for e in built.bad]
    for b in bad:
        log.warning("clip left out: %s (%s)", b["source"], b["reason"])
    config = {"study_data": {"kind": "bandai", "contents": list(settings.contents),
                             "train_styles": list(settings.train_styles), "val_styles": list(settings.val_styles),
                             "test_styles": sorted({parse_bandai_name(Path(p).stem)[1] for p in chosen["test"]})}}
    index = _write_index(study_root, config, rows)
    return index, {**config["study_data"], "left_out": bad}


def prepare_data(settings: DataSettings, cache: str | Path, progress: bool = True) -> tuple[DatasetIndex, dict[str, Any]]:
    """Make (or reuse) the study's dataset folder under ``cache`` -> (its index, a summary)."""
    cache = Path(cache)
    if settings.kind == "bandai":
        index, info = _bandai(settings, cache, progress)
    elif settings.kind == "generated":
        from poseaug_stream.data.procedural_dataset import generate_dataset

        index = generate_dataset(cache / "generated", settings.minutes, settings.seed, split=settings.split,
                                 progress=progress)
        info = {"kind": "generated", "minutes": settings.minutes, "seed": settings.seed, "split": list(settings.split)}
    else:
        index = load_dataset(settings.path)
        info = {"kind": "dataset", "path": settings.path}
    for split in ("train", "test"):
        if not index.files(split):
            raise InputError(index.root, f"data ({split})", f"the study's data has no {split} sequences")
    return index, {**info, "root": str(index.root), **split_summary(index)}


def split_summary(index: DatasetIndex) -> dict[str, Any]:
    """Clips, frames and minutes of each split."""
    out = {}
    for split in SPLITS:
        entries = [e for e in index.ok if e.split == split]
        out[split] = {"clips": len(entries), "frames": int(sum(e.frames or 0 for e in entries)),
                      "minutes": round(sum(e.duration_s or 0.0 for e in entries) / 60.0, 3)}
    return {"splits": out}
