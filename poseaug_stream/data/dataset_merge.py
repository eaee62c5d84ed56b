"""One dataset made of the splits of others, keeping every part's own train/val/test split.

Training on captured + generated motion must not re-split the parts: the dataset-1 test split that
model cards and the study report on would leak into training. ``merge_datasets`` writes an index
whose entries point at the parts' sequence files (nothing is copied) with their split, their tags
and a ``part`` tag, so ``poseaug dataset info`` shows minutes per part.

A part may weigh more in training: ``DIR:train,val@8`` lists its train sequences 8 times (each
repeat is a separate entry, so the trainer cuts it into windows at its own random phase); its
val and test sequences are listed once, so the validation and test metrics are not reweighted.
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


MAX_REPEAT = 100


def parse_part(spec: str) -> tuple[Path, tuple[str, ...], int]:
    """``DIR``, ``DIR:train,val`` or either with ``@K`` -> (folder, splits taken, train repeats)."""
    repeat = 1
    weighted = re.search(r"@([^@:/]*)$", spec)
    if weighted:
        text = weighted.group(1)
        if not text.isdigit() or not 1 <= int(text) <= MAX_REPEAT:
            raise InputError(spec, "repeat", f"@K takes the train split K times, K a whole number 1..{MAX_REPEAT} "
                             f"(got {text!r})")
        repeat, spec = int(text), spec[:weighted.start()]
    folder, _, splits = spec.rpartition(":") if re.search(r":[a-z,]+$", spec) else (spec, "", "")
    chosen = tuple(s for s in splits.split(",") if s) or SPLITS
    bad = [s for s in chosen if s not in SPLITS]
    if bad:
        raise InputError(spec, "splits", f"unknown split {bad[0]!r} (expected {', '.join(SPLITS)})")
    return Path(folder), chosen, repeat


def merge_datasets(parts: Sequence[tuple], out_dir: str | Path) -> DatasetIndex:
    """Write ``out_dir/index.json`` over the chosen splits of each part; returns the merged index.

    ``parts``: (folder, splits) or (folder, splits, train repeats), as :func:`parse_part` gives."""
    root = Path(out_dir)
    root.mkdir(parents=True, exist_ok=True)
    entries, records, names = [], [], set()
    for part in parts:
        folder, splits = part[0], part[1]
        repeat = int(part[2]) if len(part) > 2 else 1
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
            for k in range(repeat if e.split == "train" else 1):
                entries.append({**asdict(e), "id": f"{name}__{e.id}" + (f"__r{k}" if k else ""), "file": file,
                                "tags": {**(e.tags or {}), "part": name}})
        records.append({"path": str(Path(folder).resolve()), "name": name, "splits": list(splits),
                        "files": len(taken), "train_repeat": repeat, "config": index.config})
    entries.sort(key=lambda e: e["id"])
    atomic_write_json(root / INDEX_NAME, {
        "format": FORMAT_NAME, "schema_version": SCHEMA_VERSION, "config": {"merged_from": records},
        "splits": {s: sum(1 for e in entries if e["split"] == s) for s in SPLITS}, "skipped": 0,
        "entries": entries})
    return load_dataset(root)
