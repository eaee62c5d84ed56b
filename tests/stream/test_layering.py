"""The live side imports no training code: no module under ``poseaug_stream/stream`` (at any depth,
top-level or inside a function) imports ``mocap``, ``augment``, ``study`` or torch; and the body
layer below it imports nothing above itself. Read from the source with ``ast``, so a lazy import
inside a function counts as much as one at the top.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[2] / "poseaug_stream"
TRAINING = ("poseaug_stream.mocap", "poseaug_stream.augment", "poseaug_stream.study", "torch", "roma", "onnx")


def imported_modules(path: Path, root: Path = PACKAGE.parent) -> list[tuple[int, str]]:
    """(line, absolute module name) of every import in ``path`` (a file under ``root``), relative
    ones resolved against its package; ``from x import y`` also yields ``x.y`` (y may be a module)."""
    package = ".".join(path.relative_to(root).parts[:-1])
    out = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parent = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(parent + ([node.module] if node.module else []))
            out.append((node.lineno, base))
            out += [(node.lineno, f"{base}.{a.name}") for a in node.names]
    return out


def _is_under(name: str, roots: tuple[str, ...]) -> bool:
    return any(name == r or name.startswith(r + ".") for r in roots)


def _violations(folder: str, forbidden: tuple[str, ...]) -> list[str]:
    files = sorted((PACKAGE / folder).rglob("*.py"))
    assert files, f"no sources under {folder}"
    return [f"{f.relative_to(PACKAGE.parent)}:{line}: imports {name}"
            for f in files for line, name in imported_modules(f) if _is_under(name, forbidden)]


def test_the_scanner_sees_lazy_relative_and_from_imports(tmp_path):
    mod = tmp_path / "poseaug_stream" / "stream" / "x" / "mod.py"
    mod.parent.mkdir(parents=True)
    mod.write_text("import numpy\ndef f():\n    from poseaug_stream.mocap.evaluate import aggregate\n"
                   "from .. import session_eval\nfrom ...mocap import model\nimport torch.nn\n")
    names = sorted(n for _, n in imported_modules(mod, tmp_path))
    assert names == ["numpy", "poseaug_stream.mocap", "poseaug_stream.mocap.evaluate",
                     "poseaug_stream.mocap.evaluate.aggregate", "poseaug_stream.mocap.model",
                     "poseaug_stream.stream", "poseaug_stream.stream.session_eval", "torch.nn"]
    under = [_is_under(n, TRAINING) for n in ("torch.nn", "torchvision", "poseaug_stream.mocapx")]
    assert under == [True, False, False]


def test_stream_imports_no_training_code():
    bad = _violations("stream", TRAINING)
    assert not bad, "the live side imports training code:\n" + "\n".join(bad)


@pytest.mark.parametrize("upper", ["stream", "imu", "data", "mocap", "augment", "study", "commands", "cli", "demo"])
def test_body_imports_nothing_above_it(upper):
    # the torch twins (rotations_torch, kinematics_torch) are body maths too; only upward imports are refused
    bad = _violations("body", (f"poseaug_stream.{upper}",))
    assert not bad, "the body layer imports from above it:\n" + "\n".join(bad)
