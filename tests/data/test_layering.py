"""The layering rule of ``data/``: it is the bottom of the pipeline (data -> augment -> imu -> mocap -> stream).

Every module under ``poseaug_stream/data/`` imports, from this package, only ``data``, ``body``
(skeleton, rotations, IK), ``utils`` and ``errors``; never ``imu``, ``augment``, ``mocap``,
``stream``, ``study``, ``commands`` or ``cli``. Records used on both sides of the data/imu line
(:class:`~poseaug_stream.data.imu_sequence.ImuSequence`) therefore live in ``data/``, and ``imu/``
imports them from there. The scan reads the source (AST), so imports inside functions count too.
"""

from __future__ import annotations

import ast
from pathlib import Path

import poseaug_stream

PACKAGE_DIR = Path(poseaug_stream.__file__).parent
DATA_DIR = PACKAGE_DIR / "data"
#: Top-level subpackages/modules of poseaug_stream that data/ may import.
ALLOWED = frozenset({"data", "body", "utils", "errors"})


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE_DIR.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def project_imports(source: str, module: str, is_package: bool = False) -> list[tuple[int, str]]:
    """``(line, imported module)`` for every import of ``poseaug_stream.*`` in ``source``.

    Relative imports are resolved against ``module`` (the dotted name of the file's module;
    ``is_package`` for an ``__init__``). ``from poseaug_stream import imu`` counts as ``poseaug_stream.imu``.
    """
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = module.split(".")
                anchor = anchor[: len(anchor) - node.level + (1 if is_package else 0)]
                base = ".".join([*anchor, base] if base else anchor)
            if base == "poseaug_stream":
                found += [(node.lineno, f"poseaug_stream.{alias.name}") for alias in node.names]
            else:
                found.append((node.lineno, base))
    return sorted((line, name) for line, name in found if name == "poseaug_stream" or name.startswith("poseaug_stream."))


def layer_violations(source: str, module: str, is_package: bool = False) -> list[str]:
    """``"module:line imports name"`` for each import of a layer ``data/`` must not use."""
    bad = []
    for line, name in project_imports(source, module, is_package):
        top = name.split(".")[1] if "." in name else ""
        if top not in ALLOWED:
            bad.append(f"{module}:{line} imports {name}")
    return bad


def test_data_imports_nothing_above_it():
    files = sorted(DATA_DIR.rglob("*.py"))
    assert len(files) > 20  # the scan sees the whole package, procedural motion included
    violations = []
    for path in files:
        violations += layer_violations(path.read_text(encoding="utf-8"), _module_name(path), path.name == "__init__.py")
    assert violations == []


def test_imu_sequence_is_a_data_record_that_imu_uses():
    from poseaug_stream.data.imu_sequence import ImuSequence
    from poseaug_stream.imu import synth

    assert ImuSequence.__module__ == "poseaug_stream.data.imu_sequence"
    assert synth.ImuSequence is ImuSequence
    assert not (PACKAGE_DIR / "imu" / "record.py").exists()


def test_the_scan_catches_upward_imports_in_every_form():
    source = (
        "import numpy as np\n"
        "from poseaug_stream.body.rotations import axis_angle_to_matrix\n"
        "from poseaug_stream.imu.sites import site_names\n"
        "import poseaug_stream.mocap.model\n"
        "from poseaug_stream import stream\n"
        "def late():\n"
        "    from ...augment import jitter\n"
        "    from ..motion import MotionSequence\n"
    )
    assert layer_violations(source, "poseaug_stream.data.procedural.gait") == [
        "poseaug_stream.data.procedural.gait:3 imports poseaug_stream.imu.sites",
        "poseaug_stream.data.procedural.gait:4 imports poseaug_stream.mocap.model",
        "poseaug_stream.data.procedural.gait:5 imports poseaug_stream.stream",
        "poseaug_stream.data.procedural.gait:7 imports poseaug_stream.augment",
    ]
    # a relative import from a package's __init__ resolves against the package itself
    assert layer_violations("from ..imu import record\n", "poseaug_stream.data", is_package=True) == [
        "poseaug_stream.data:1 imports poseaug_stream.imu"
    ]
