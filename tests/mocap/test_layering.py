"""The layering rule of ``mocap/`` (TransPose: model, training, evaluation, export): it sits below the
study. Nothing under ``poseaug_stream/mocap/`` imports ``poseaug_stream.augment`` (PoseAugment is
what the study compares, not something TransPose needs) or ``poseaug_stream.study`` (the study
uses TransPose, never the other way round). The scan reads the source (AST), so imports inside
functions count too.
"""

from __future__ import annotations

from pathlib import Path

import poseaug_stream
from tests.data.test_layering import project_imports

PACKAGE_DIR = Path(poseaug_stream.__file__).parent
MOCAP_DIR = PACKAGE_DIR / "mocap"
FORBIDDEN = ("poseaug_stream.augment", "poseaug_stream.study")


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE_DIR.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def mocap_violations(source: str, module: str, is_package: bool = False) -> list[str]:
    """``"module:line imports name"`` for each import of the augmentation or the study."""
    return [f"{module}:{line} imports {name}" for line, name in project_imports(source, module, is_package)
            if any(name == f or name.startswith(f + ".") for f in FORBIDDEN)]


def test_mocap_imports_neither_augment_nor_the_study():
    files = sorted(MOCAP_DIR.rglob("*.py"))
    assert len(files) >= 8  # the whole package (model, train, evaluate, export, ...), not an empty glob
    assert not (MOCAP_DIR / "experiment").exists()  # the study is its own package now
    violations = []
    for path in files:
        violations += mocap_violations(path.read_text(encoding="utf-8"), _module_name(path), path.name == "__init__.py")
    assert violations == []


def test_the_scan_catches_augment_and_study_imports():
    source = (
        "from poseaug_stream.mocap.model import TransPoseNet\n"
        "import poseaug_stream.augment.metrics\n"
        "def late():\n"
        "    from ..study.report import write_report\n"
        "    from poseaug_stream import augment\n"
        "    from poseaug_stream.augmented_thing import x\n"
    )
    assert mocap_violations(source, "poseaug_stream.mocap.train") == [
        "poseaug_stream.mocap.train:2 imports poseaug_stream.augment.metrics",
        "poseaug_stream.mocap.train:4 imports poseaug_stream.study.report",
        "poseaug_stream.mocap.train:5 imports poseaug_stream.augment",
    ]
