"""Training sets from folders of motion files: one sequence file each plus a JSON index.

``build_dataset(sources, out_dir)`` imports every BVH, AMASS ``.npz`` and DIP ``.pkl`` it finds
(folders recursively, globs, single files) with :func:`poseaug_stream.data.importers.import_motion`
(BVH through :func:`poseaug_stream.data.bvh.import_bvh`, which also reports the retargeting
error) at one frame rate, writes ``sequences/<id>.npz`` atomically and keeps ``index.json``:

``{"format": "poseaug_stream.dataset", "schema_version": 1, "config": {...}, "splits": {...},
"entries": [{"id", "source", "source_size", "source_mtime_ns", "status": "ok"|"skipped"|"failed",
"reason", "file", "split", "frames", "fps", "duration_s", "name", "gender", "quality", "tags"}, ...],
"selection": {"include", "exclude", "tags", "excluded": {rule: count}}}``

A corpus config (:mod:`poseaug_stream.data.corpus`) selects files by include/exclude globs (the
rule that keeps reserved evaluation clips out) and tags each entry from its file name (content,
style, take), which :mod:`poseaug_stream.data.dataset_summary` turns into minutes per tag.

Splits are by file: the ``ok`` ids are ordered by ``sha256(f"{seed}:{id}")`` and cut at the
fractions (default 80/10/10), so they are exact in count, do not depend on the order files are
found, and adding a file moves at most the files at the cut points. Bad files (an ``InputError``:
``skipped``; anything else: ``failed``) are recorded with the reason, logged, and never stop the
build. Builds resume: a file whose index entry matches its size, mtime and the build config
(and whose output exists) is not imported again; the index is rewritten atomically as results
arrive, and temp files of an interrupted write are removed on the next run.
"""

from __future__ import annotations

import glob as globlib
import hashlib
import json
import logging
import re
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Iterable, Sequence

from poseaug_stream.data.corpus import SourceSelection
from poseaug_stream.errors import InputError, PoseaugError
from poseaug_stream.utils.input_files import check_input_file, read_input_text
from poseaug_stream.utils.atomic import atomic_write_json

log = logging.getLogger(__name__)

FORMAT_NAME = "poseaug_stream.dataset"
SCHEMA_VERSION = 1
INDEX_NAME = "index.json"
SEQUENCE_DIR = "sequences"
MOTION_SUFFIXES = (".bvh", ".npz", ".pkl")
SPLITS = ("train", "val", "test")
# Rewrite the index at most this often while a build runs (the final write always happens), so an
# interrupted build keeps almost all finished files without rewriting a large index per file.
_INDEX_FLUSH_S = 2.0


@dataclass(frozen=True)
class BuildConfig:
    """How sequences are made; a change invalidates earlier outputs on resume.

    Attributes:
        fps: output frame rate (60 Hz: the rate of every later stage).
        seed: split seed.
        split: train/val/test fractions (sum 1).
        mapping: BVH joint mapping file (None: built-in mappings / name heuristics).
        unit: BVH length unit (None: detected per file).
    """

    fps: float = 60.0
    seed: int = 0
    split: tuple[float, float, float] = (0.8, 0.1, 0.1)
    mapping: str | None = None
    unit: str | None = None

    def __post_init__(self) -> None:
        if not (self.fps > 0):
            raise ValueError(f"fps must be positive, got {self.fps}")
        if len(self.split) != 3 or min(self.split) < 0 or abs(sum(self.split) - 1.0) > 1e-6:
            raise ValueError(f"split must be three non-negative fractions summing to 1, got {self.split}")
        object.__setattr__(self, "split", tuple(float(x) for x in self.split))

    def as_json(self) -> dict[str, Any]:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self).items()}


@dataclass(frozen=True)
class DatasetEntry:
    """One source file in the index (see the module docstring for the fields)."""

    id: str
    source: str
    source_size: int
    source_mtime_ns: int
    status: str
    reason: str | None = None
    file: str | None = None
    split: str | None = None
    frames: int | None = None
    fps: float | None = None
    duration_s: float | None = None
    name: str | None = None
    gender: str | None = None
    quality: dict[str, Any] | None = None
    tags: dict[str, str] | None = None


@dataclass(frozen=True)
class DatasetIndex:
    """A built dataset: its folder, config and entries; ``files(split)`` for training code.

    ``selection`` is the include/exclude rule the build applied and how many files each rule
    kept out (``{"include": [...], "exclude": [...], "tags": ..., "excluded": {rule: count}}``).
    """

    root: Path
    config: dict[str, Any]
    entries: tuple[DatasetEntry, ...] = field(default=())
    selection: dict[str, Any] = field(default_factory=dict)

    def files(self, split: str | None = None) -> list[Path]:
        """Sequence files (``load_motion``-able) of ``split`` ("train", "val", "test"; None: all), sorted by id."""
        if split is not None and split not in SPLITS:
            raise ValueError(f"split must be one of {SPLITS} or None, got {split!r}")
        return [self.root / e.file for e in self.ok if e.file and (split is None or e.split == split)]

    @property
    def ok(self) -> list[DatasetEntry]:
        return [e for e in self.entries if e.status == "ok"]

    @property
    def bad(self) -> list[DatasetEntry]:
        return [e for e in self.entries if e.status != "ok"]

    def duration_s(self, split: str | None = None) -> float:
        return float(sum(e.duration_s or 0.0 for e in self.ok if split is None or e.split == split))


def collect_sources(sources: Iterable[str | Path]) -> list[tuple[str, Path]]:
    """``(id, path)`` of every motion file under ``sources`` (folders, globs, files), sorted by id.

    The id is the path relative to the folder given (prefixed by that folder's name), or to the
    fixed part of a glob, or the file name; without suffix, ``/`` -> ``__``. When two files would
    share an id (``a.bvh`` and ``a.npz``) both keep their suffix in it.
    """
    return [(sid, path) for sid, path, _ in _collect(sources)]


def _collect(sources: Iterable[str | Path]) -> list[tuple[str, Path, str]]:
    """``(id, path, path relative to its source folder)`` of every motion file, sorted by id."""
    found: dict[Path, tuple[str, str]] = {}  # resolved path -> (id base, path relative to its source)
    for src in sources:
        s = str(src)
        p = Path(s)
        if p.is_dir():
            for f in sorted(p.rglob("*")):
                if f.is_file() and f.suffix.lower() in MOTION_SUFFIXES:
                    rel = f.relative_to(p)
                    found.setdefault(f.resolve(), (str(Path(p.resolve().name) / rel), rel.as_posix()))
        elif p.is_file():
            found.setdefault(p.resolve(), (p.name, p.name))
        elif globlib.has_magic(s):
            fixed = Path(s).parts[:_fixed_depth(s)]  # the folder part before the first wildcard
            base = Path(*fixed) if fixed else Path(".")
            hits = [Path(h) for h in sorted(globlib.glob(s, recursive=True))]
            files = [h for h in hits if h.is_file() and h.suffix.lower() in MOTION_SUFFIXES]
            if not files:
                log.warning("%s matches no motion files (%s)", s, ", ".join(MOTION_SUFFIXES))
            for f in files:
                rel = f.relative_to(base) if f.is_relative_to(base) else Path(f.name)
                found.setdefault(f.resolve(), (str(rel), rel.as_posix()))
        else:
            raise InputError(s, None, "no such file or folder")
    stems: dict[str, list[tuple[Path, str]]] = {}
    for path, (rel_id, rel) in found.items():
        stems.setdefault(_clean_id(str(Path(rel_id).with_suffix(""))), []).append((path, rel))
    out = []
    for sid, paths in stems.items():
        for path, rel in paths:
            key = sid if len(paths) == 1 else f"{sid}_{path.suffix.lstrip('.').lower()}"
            out.append((key, path, rel))
    return sorted(out)


def _fixed_depth(pattern: str) -> int:
    parts = Path(pattern).parts
    return next((i for i, part in enumerate(parts) if globlib.has_magic(part)), len(parts))


def _clean_id(rel: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "_", rel.replace("\\", "/").replace("/", "__")).strip("_")


def _import_one(task: tuple[str, str, str, dict[str, Any]]) -> dict[str, Any]:
    """Worker: import one file, write its sequence; never raises for a bad file."""
    sid, source, out, cfg = task
    src = Path(source)
    stat = src.stat()
    base = {"id": sid, "source": source, "source_size": stat.st_size, "source_mtime_ns": stat.st_mtime_ns}
    try:
        from poseaug_stream.data.motion import save_motion

        quality = None
        if src.suffix.lower() == ".bvh":
            from poseaug_stream.data.bvh import import_bvh

            res = import_bvh(src, fps=cfg["fps"], mapping=cfg["mapping"], unit=cfg["unit"])
            motion, rep = res.motion, res.report
            quality = {k: rep[k] for k in ("mapping", "mean_bone_dir_err_deg", "max_bone_dir_err_deg",
                                           "joints_mapped", "source_fps")}
        else:
            from poseaug_stream.data.importers import import_motion

            motion = import_motion(src, fps=cfg["fps"])
        save_motion(out, motion)
    except PoseaugError as exc:
        return {**base, "status": "skipped", "reason": str(exc)}
    except Exception as exc:  # a bug or an unreadable file of a kind we do not know: record, go on
        log.debug("failed on %s", source, exc_info=True)
        return {**base, "status": "failed", "reason": f"{type(exc).__name__}: {exc}"}
    return {**base, "status": "ok", "frames": motion.num_frames, "fps": motion.fps,
            "duration_s": round(motion.duration_s, 6), "name": motion.name, "gender": motion.gender,
            "quality": quality}


def assign_splits(ids: Sequence[str], seed: int, fractions: Sequence[float]) -> dict[str, str]:
    """id -> "train"/"val"/"test": order by ``sha256(f"{seed}:{id}")``, cut at the fractions."""
    order = sorted(ids, key=lambda i: hashlib.sha256(f"{seed}:{i}".encode()).hexdigest())
    n = len(order)
    n_train = int(round(fractions[0] * n))
    n_val = min(n - n_train, int(round(fractions[1] * n)))
    return {i: ("train" if k < n_train else "val" if k < n_train + n_val else "test") for k, i in enumerate(order)}


def _index_json(config: BuildConfig, entries: dict[str, dict[str, Any]],
                selection: dict[str, Any] | None = None) -> dict[str, Any]:
    rows = [entries[k] for k in sorted(entries)]
    counts = {s: sum(1 for e in rows if e.get("split") == s) for s in SPLITS}
    out = {"format": FORMAT_NAME, "schema_version": SCHEMA_VERSION, "config": config.as_json(),
           "splits": counts, "skipped": sum(1 for e in rows if e["status"] != "ok"), "entries": rows}
    if selection is not None:
        out["selection"] = selection
    return out


def _read_index(path: Path) -> dict[str, Any] | None:
    if not path.exists():
        return None
    try:
        data = json.loads(read_input_text(path))
    except (ValueError, RecursionError) as exc:
        raise InputError(path, None, f"unreadable dataset index ({exc}); remove it to rebuild") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT_NAME:
        raise InputError(path, "format", f"not a dataset index (expected {FORMAT_NAME!r})")
    if not isinstance(data.get("schema_version", 0), int):
        raise InputError(path, "schema_version", f"must be an integer, got {str(data['schema_version'])[:40]}")
    if data.get("schema_version", 0) > SCHEMA_VERSION:
        raise InputError(path, "schema_version", f"index is version {data['schema_version']}, this toolkit reads <= {SCHEMA_VERSION}")
    return data


def _reusable(old: dict[str, Any] | None, source: Path, root: Path) -> bool:
    if old is None:
        return False
    try:
        st = source.stat()
    except OSError:
        return False
    if old["source_size"] != st.st_size or old["source_mtime_ns"] != st.st_mtime_ns:
        return False
    return old["status"] != "ok" or (old.get("file") is not None and (root / old["file"]).is_file())


def build_dataset(sources: Sequence[str | Path], out_dir: str | Path, config: BuildConfig | None = None,
                  workers: int = 1, progress: bool = True, selection: SourceSelection | None = None) -> DatasetIndex:
    """Build (or resume) a dataset in ``out_dir`` from ``sources``; returns its index.

    ``workers`` > 1 imports files in that many processes. Files already done with the same
    config are kept (see the module docstring); entries whose source is no longer among
    ``sources`` are dropped from the index (their sequence files are left in place).
    ``selection`` (:class:`~poseaug_stream.data.corpus.SourceSelection`) keeps files out by rule
    and tags entries from their names; a file it excludes is never imported, and a sequence an
    earlier build made from it is deleted, so no later stage can pick it up by globbing.
    """
    config = config or BuildConfig()
    selection = selection or SourceSelection()
    root = Path(out_dir)
    seq_dir = root / SEQUENCE_DIR
    seq_dir.mkdir(parents=True, exist_ok=True)
    for tmp in seq_dir.glob(".*.tmp*"):  # left by a write killed mid-way (atomic_path's temp files)
        tmp.unlink()
    found, excluded = _select(_collect(sources), selection)
    old = _read_index(root / INDEX_NAME)
    same_config = old is not None and old.get("config") == config.as_json()
    if old is not None and not same_config:
        log.info("build config changed since the last build: importing every file again")
    if old is not None:
        _remove_excluded_outputs(root, old["entries"], {sid for sid, _, _ in excluded})
    previous = {e["id"]: e for e in old["entries"]} if same_config else {}
    entries: dict[str, dict[str, Any]] = {}
    todo = []
    tags = {sid: selection.tags_of(path) for sid, path in found}
    cfg = {"fps": config.fps, "mapping": config.mapping, "unit": config.unit}
    for sid, path in found:
        prev = previous.get(sid)
        if prev is not None and prev["source"] == str(path) and _reusable(prev, path, root):
            entries[sid] = {**prev, "tags": tags[sid]}
        else:
            todo.append((sid, str(path), str(seq_dir / f"{sid}.npz"), cfg))
    counts: dict[str, int] = {}
    for _, _, why in excluded:
        counts[why] = counts.get(why, 0) + 1
    chosen = {**selection.as_json(), "excluded": counts}
    log.info("%d motion files: %d to import, %d already built, %d excluded by rule", len(found), len(todo),
             len(found) - len(todo), len(excluded))
    last_flush = time.monotonic()
    try:
        for result in _run(todo, workers, progress):
            if result["status"] == "ok":
                result["file"] = f"{SEQUENCE_DIR}/{result['id']}.npz"
            else:
                log.warning("skipped %s: %s", result["source"], result["reason"])
            result["tags"] = tags[result["id"]]
            entries[result["id"]] = result
            if time.monotonic() - last_flush > _INDEX_FLUSH_S:
                atomic_write_json(root / INDEX_NAME, _index_json(config, entries, chosen))
                last_flush = time.monotonic()
    finally:
        splits = assign_splits([k for k, e in entries.items() if e["status"] == "ok"], config.seed, config.split)
        for k, e in entries.items():
            e["split"] = splits.get(k)
        atomic_write_json(root / INDEX_NAME, _index_json(config, entries, chosen))
    return load_dataset(root)


def _select(found: list[tuple[str, Path, str]], selection: SourceSelection
            ) -> tuple[list[tuple[str, Path]], list[tuple[str, Path, str]]]:
    """Split collected files into ``(id, path)`` taken and ``(id, path, reason)`` kept out by ``selection``."""
    kept, excluded = [], []
    for sid, path, rel in found:
        why = selection.rejects(rel)
        if why is None:
            kept.append((sid, path))
        else:
            excluded.append((sid, path, why))
    return kept, excluded


def _remove_excluded_outputs(root: Path, old_entries: list[dict[str, Any]], excluded_ids: set[str]) -> None:
    for e in old_entries:
        if e["id"] in excluded_ids and e.get("file"):
            out = root / e["file"]
            if out.is_file():
                out.unlink()
                log.info("removed %s: its source is now excluded by rule", out)


def _run(todo: list, workers: int, progress: bool):
    from tqdm import tqdm

    bar = tqdm(total=len(todo), unit="file", desc="dataset", disable=not progress or not todo)
    try:
        if workers <= 1 or len(todo) <= 1:
            for task in todo:
                yield _import_one(task)
                bar.update()
            return
        import multiprocessing as mp

        # spawn: workers start clean (no forked locks or threads of the parent)
        with mp.get_context("spawn").Pool(min(workers, len(todo))) as pool:
            for result in pool.imap_unordered(_import_one, todo):
                yield result
                bar.update()
    finally:
        bar.close()


def load_dataset(path: str | Path) -> DatasetIndex:
    """Read a dataset folder (or its ``index.json``) built by :func:`build_dataset`."""
    path = Path(path)
    if path.suffix != ".json" and path.exists() and not path.is_dir():
        check_input_file(path)  # a FIFO or device is named as such
        raise InputError(path, None, "is a file, not a dataset folder or its index.json")
    index = path if path.suffix == ".json" else path / INDEX_NAME
    data = _read_index(index)
    if data is None:
        raise InputError(index, None, "no such dataset index (build one with 'poseaug dataset build')")
    names = {f for f in DatasetEntry.__dataclass_fields__}
    try:
        entries = tuple(DatasetEntry(**{k: v for k, v in e.items() if k in names}) for e in data["entries"])
    except (KeyError, TypeError, AttributeError) as exc:
        raise InputError(index, "entries", f"malformed entry ({exc})") from None
    selection = data.get("selection", {})
    return DatasetIndex(index.parent, data.get("config", {}), entries,
                        selection if isinstance(selection, dict) else {})
