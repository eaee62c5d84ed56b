"""One entry point for every motion format: ``import_motion(path, fps=60)``.

Formats register here by file suffix (a table, not code branches); each reader returns a
``MotionSequence`` at its native rate and this module resamples it. An ``.npz`` is our own format
when it says so in its ``format`` field, otherwise an AMASS file.
"""

from __future__ import annotations

import importlib
from pathlib import Path
from typing import Any

from poseaug_stream.data.motion import FORMAT_NAME, MotionSequence, load_motion
from poseaug_stream.errors import InputError
from poseaug_stream.utils.input_files import check_input_file
from poseaug_stream.utils.npz import npz_format, open_npz

# suffix -> "module:function"; readers take (path, **options) and return a MotionSequence.
IMPORTERS: dict[str, str] = {
    ".npz": "poseaug_stream.data.amass:read_amass",
    ".pkl": "poseaug_stream.data.dip:read_dip_motion",
    ".bvh": "poseaug_stream.data.bvh:read_bvh_motion",
}


def _is_own_npz(path: Path) -> bool:
    with open_npz(path, expected="our motion .npz or an AMASS .npz") as data:
        return npz_format(data, path) == FORMAT_NAME


def read_any(path: str | Path, **options: Any) -> MotionSequence:
    """Read ``path`` with the reader its suffix selects, at the file's native frame rate."""
    path = check_input_file(path)
    suffix = path.suffix.lower()
    if suffix == ".npz" and _is_own_npz(path):
        return load_motion(path)
    if suffix not in IMPORTERS:
        raise InputError(path, None, f"unknown motion format {suffix!r} (known: {', '.join(sorted(IMPORTERS))})")
    module, func = IMPORTERS[suffix].split(":")
    return getattr(importlib.import_module(module), func)(path, **options)


def import_motion(path: str | Path, fps: float | None = 60.0, **options: Any) -> MotionSequence:
    """Read any supported motion file and resample it to ``fps`` (``None`` keeps the native rate)."""
    motion = read_any(path, **options)
    if fps is None or abs(motion.fps - fps) < 1e-9:
        return motion
    from poseaug_stream.data.resample import resample_motion

    return resample_motion(motion, fps)
