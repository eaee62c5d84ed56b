"""Which extra installs each optional dependency, and the one-line error that says so.

The core install is the live bridge (``poseaug stream``, ``poseaug mock-device``, replay,
calibration, recording); training, the physics stage, plots and the network sinks come in the
extras of ``pyproject.toml``. The import sites stay plain imports: a command that reaches a
module of an extra that is not installed raises ``ModuleNotFoundError``, and the CLI turns it
into :class:`~poseaug_stream.errors.MissingExtraError` with :func:`missing_extra` (one line
naming the extra, exit code 2). A test keeps the table in step with ``pyproject.toml``.
"""

from __future__ import annotations

import importlib.util

from poseaug_stream.errors import MissingExtraError

# import name -> (distribution to install, the extra that installs it)
EXTRA_OF_MODULE: dict[str, tuple[str, str]] = {
    "torch": ("torch", "train"),
    "roma": ("roma", "train"),
    "safetensors": ("safetensors", "train"),
    "onnx": ("onnx", "train"),
    "pinocchio": ("pin", "physics"),
    "proxsuite": ("proxsuite", "physics"),
    "daqp": ("daqp", "physics"),
    "quadprog": ("quadprog", "physics"),
    "piqp": ("piqp", "physics"),
    "matplotlib": ("matplotlib", "plot"),
    "rerun": ("rerun-sdk", "viz"),
    "ray": ("ray", "dist"),
    "pythonosc": ("python-osc", "vmc"),
    "pylsl": ("pylsl", "lsl"),
}


def _installed(top: str) -> bool:
    try:
        return importlib.util.find_spec(top) is not None
    except (ImportError, ValueError):  # a blocked or half-removed package has no usable spec
        return False


def missing_extra(exc: ImportError) -> MissingExtraError | None:
    """The :class:`MissingExtraError` for ``exc`` when it says a module of an extra is not
    installed; None for anything else (a missing submodule of an installed package is a broken
    install or a bug, not a missing extra, and is left to propagate)."""
    if not isinstance(exc, ModuleNotFoundError) or not exc.name:
        return None
    top = exc.name.split(".")[0]
    if top not in EXTRA_OF_MODULE or _installed(top):
        return None
    package, extra = EXTRA_OF_MODULE[top]
    return MissingExtraError(package, extra)
