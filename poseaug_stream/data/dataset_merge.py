"""One dataset made of the splits of others, keeping every part's own train/val/test split.

Training on captured + generated motion must not re-split the parts: the dataset-1 test split that
model cards and the study report on would leak into training. ``merge_datasets`` writes an index
whose entries point at the parts' sequence files (nothing is copied) with their split, their tags
and a ``part`` tag, so ``poseaug dataset info`` shows minutes per part.
"""

from __future__ import annotations

import os
import re
from dataclasses import asdict
from pathlib import Path
from typing import Sequence

from poseaug_stream.data.dataset import FORMAT_NAME, INDEX_NAME, SCHEMA_VERSION, SPLITS, DatasetIndex, load_dataset
from poseaug_stream.errors import InputError
from poseaug_stream.utils.atomic import atomic_write_json


def parse_part(spec: str) -> tuple[Path, tuple[str, ...]]:
    """``DIR`` or ``DIR:train,val`` -> (folder, splits taken)."""
    folder, _, splits = spec.rpartition(":") if re.search(r":[a-z,]+$", spec) else (spec, "", "")
    chosen = tuple(s for s in splits.split(",") if s) or SPLITS
    bad = [s for s in chosen if s not in SPLITS]
    if bad:
        raise InputError(spec, "splits", f"unknown split {bad[0]!r} (expected {', '.join(SPLITS)})")
    return Path(folder), chosen


def merge_datasets(parts: Sequence[tuple[str | Path, Sequence[str]]], out_dir: str | Path) -> DatasetIndex:
    """Write ``out_dir/index.json`` over the chosen splits of each part; returns the merged index."""
    root = Path(out_dir)
    root.mkdir(parents=True, exist_ok=True)
    entries, records, names = [], [], set()
    for folder, splits in parts:
        index = load_dataset(folder)
        name = Path(index.root).resolve().name
        while name in names:  # two parts with one folder name: keep ids unique
            name += "_"
        names.add(name)
        taken = [e for e in index.ok if e.split in splits]
        if not taken:
            raise InputError(folder, "splits", f"has no sequences in {', '.join(splits)}")
        for e in taken:
            target = (index.root / e.file).resolve()
            try:
                file = os.path.relpath(target, root.resolve())
            except ValueError:  # another drive (Windows): an absolute path
                file = str(target)
            entries.append({**asdict(e), "id": f"{name}__{e.id}", "file": file,
                            "tags": {**(e.tags or {}), "part": name}})
        records.append({"path": str(Path(folder).resolve()), "name": name, "splits": list(splits),
                        "files": len(taken), "config": index.config})
    entries.sort(key=lambda e: e["id"])
    atomic_write_json(root / INDEX_NAME, {
        "format": FORMAT_NAME, "schema_version": SCHEMA_VERSION, "config": {"merged_from": records},
        "splits": {s: sum(1 for e in entries if e["split"] == s) for s in SPLITS}, "skipped": 0,
        "entries": entries})
    return load_dataset(root)
