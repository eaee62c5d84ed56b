"""Atomic file writes: write a temp file in the target folder, fsync, then rename.

A crash at any point leaves either the old file or the complete new one on disk, never a
half-written file. Every writer in the package goes through here; :func:`read_json_object`
is the reader for the JSON files they keep updating (missing or unreadable -> start afresh).

Files get the permissions of any newly created file (0666 less the umask: 0644 by default), not
the 0600 of :func:`tempfile.mkstemp`, so a user's other tools can read what we wrote. A rewrite
takes the writer's umask too, like any tool that writes a new file and renames it into place.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import secrets
from pathlib import Path
from typing import Any, Iterator

import numpy as np


@contextlib.contextmanager
def atomic_path(path: str | Path, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; on success rename it onto ``path``.

    The temp file keeps the target's suffix (or ``suffix``) because some writers
    (``np.savez``) append an extension when it is missing.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    sfx = path.suffix if suffix is None else suffix
    tmp_path = _create_temp(path.parent, f".{path.name}.", f".tmp{sfx}")
    mode = tmp_path.stat().st_mode & 0o777  # 0666 less the umask, as the kernel applied it
    try:
        yield tmp_path
        # A writer that replaces the file instead of writing into it (safetensors' save_file
        # creates it anew, 0600) would otherwise decide the mode: give back the umask's.
        if tmp_path.stat().st_mode & 0o777 != mode:
            os.chmod(tmp_path, mode)
        with open(tmp_path, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp_path, path)
    finally:
        if tmp_path.exists():
            tmp_path.unlink()


def _create_temp(folder: Path, prefix: str, suffix: str) -> Path:
    """A new empty file ``folder/PREFIX<random>SUFFIX`` created with mode 0666, which the kernel
    reduces by the umask (reading the umask in Python would mean setting it, racing other threads)."""
    for _ in range(100):
        candidate = folder / f"{prefix}{secrets.token_hex(4)}{suffix}"
        try:
            fd = os.open(candidate, os.O_CREAT | os.O_EXCL | os.O_WRONLY | getattr(os, "O_CLOEXEC", 0), 0o666)
        except FileExistsError:
            continue
        os.close(fd)
        return candidate
    raise FileExistsError(f"no free temporary file name {prefix}*{suffix} in {folder}")


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def atomic_write_text(path: str | Path, text: str) -> None:
    """Write UTF-8 ``text`` to ``path`` atomically."""
    atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(path: str | Path, obj: Any, indent: int = 2) -> None:
    """Write ``obj`` as JSON to ``path`` atomically (keys sorted for stable diffs)."""
    atomic_write_text(path, json.dumps(obj, indent=indent, sort_keys=True) + "\n")


def read_json_object(path: str | Path) -> dict[str, Any]:
    """The JSON object in ``path``, or ``{}`` when the file is missing, unreadable or not an object
    (for files that are only ever a cache of earlier results, never the sole copy of data)."""
    try:
        obj = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    return obj if isinstance(obj, dict) else {}


def atomic_savez(path: str | Path, compress: bool = True, **arrays: np.ndarray) -> None:
    """``np.savez(_compressed)`` to ``path`` atomically (no pickled objects allowed)."""
    buf = io.BytesIO()
    (np.savez_compressed if compress else np.savez)(buf, **arrays)
    atomic_write_bytes(path, buf.getvalue())
