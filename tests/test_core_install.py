"""The core install alone runs the live bridge: ``pip install`` of the package WITHOUT extras into
a fresh venv, then ``poseaug mock-device`` and ``poseaug stream`` (the shipped ONNX model, over a
pty) from that venv produce a pose per frame, while ``import torch`` fails there and a training
command says which extra to install.

The package is installed from a copy of its sources (pyproject, README, the package), not
in place, so the build leaves nothing in the checkout. The dependencies come from the package
index (pip's cache, where the index allows caching): 20-50 s, under 90 s for the whole module;
when the index cannot be reached the test skips and says so.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from poseaug_stream.data.imu_sequence import save_imu
from poseaug_stream.stream.inference import DEFAULT_MODEL
from tests.conftest import REPO_ROOT
from tests.stream.live_helpers import walk_imu

pytestmark = pytest.mark.slow

# What pip prints when the index is out of reach (no network, no DNS, a proxy refusing; "from
# versions: none" for setuptools or numpy, which always have versions there), as opposed to a
# real install failure, which fails the test.
_OFFLINE = ("(from versions: none)", "NewConnectionError", "Failed to establish a new connection",
            "Temporary failure in name resolution",
            "Name or service not known", "Network is unreachable", "ConnectTimeoutError", "ReadTimeoutError",
            "ProxyError", "Could not fetch URL", "Connection refused")


def _copy_sources(dest: Path) -> Path:
    dest.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(REPO_ROOT / name, dest / name)
    shutil.copytree(REPO_ROOT / "poseaug_stream", dest / "poseaug_stream",
                    ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    return dest


@pytest.fixture(scope="module")
def core_venv(tmp_path_factory) -> Path:
    if not DEFAULT_MODEL.is_file():
        pytest.skip(f"shipped model missing: {DEFAULT_MODEL.name}")
    root = tmp_path_factory.mktemp("core")
    venv = root / "venv"
    made = subprocess.run([sys.executable, "-m", "venv", str(venv)], capture_output=True, text=True, timeout=120)
    if made.returncode != 0:
        pytest.skip(f"package missing: python3-venv ({made.stderr.strip().splitlines()[-1:]})")
    src = _copy_sources(root / "src")
    t0 = time.monotonic()
    # --no-compile: byte-compiling scipy's sources took about half of the install
    pip = subprocess.run([str(venv / "bin" / "python"), "-m", "pip", "install", "-q", "--disable-pip-version-check",
                          "--no-compile", str(src)], capture_output=True, text=True, timeout=600)
    if pip.returncode != 0:
        if any(marker in pip.stderr for marker in _OFFLINE):
            pytest.skip("package index not reachable: the core install could not download its dependencies")
        pytest.fail(f"pip install of the core package failed:\n{pip.stderr[-3000:]}")
    print(f"core install: {time.monotonic() - t0:.1f} s")
    return venv


def _py(venv: Path, code: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(venv / "bin" / "python"), "-c", code], capture_output=True, text=True, timeout=60,
                          cwd=venv.parent)


def test_the_core_install_has_no_training_stack(core_venv):
    where = _py(core_venv, "import poseaug_stream, onnxruntime, serial, hid, scipy; print(poseaug_stream.__file__)")
    assert where.returncode == 0, where.stderr
    assert Path(where.stdout.strip()).is_relative_to(core_venv)  # the installed copy, not the checkout
    for module in ("torch", "matplotlib", "pinocchio", "proxsuite", "onnx", "roma", "safetensors"):
        out = _py(core_venv, f"import {module}")
        assert out.returncode == 1 and f"No module named '{module}'" in out.stderr, module


def test_mock_device_and_stream_from_the_core_install(core_venv, tmp_path):
    save_imu(tmp_path / "imu.npz", walk_imu(3.0))
    poseaug = str(core_venv / "bin" / "poseaug")
    link = tmp_path / "tty"
    mock = subprocess.Popen([poseaug, "mock-device", "--replay", str(tmp_path / "imu.npz"), "--link", str(link),
                             "--stats-json", str(tmp_path / "mock.json")],
                            cwd=tmp_path, stderr=subprocess.PIPE, text=True)
    try:
        end = time.monotonic() + 30
        while time.monotonic() < end and not link.is_symlink() and mock.poll() is None:
            time.sleep(0.02)
        assert link.is_symlink(), f"no link from the mock device: {mock.stderr.read() if mock.poll() else ''}"
        # a non-editable install has no models/ beside it: the shipped model is named explicitly
        stream = subprocess.run([poseaug, "stream", "--serial", str(link), "--model", str(DEFAULT_MODEL),
                                 "--seconds", "2", "--stats-json", str(tmp_path / "stats.json"), "--quiet"],
                                cwd=tmp_path, capture_output=True, text=True, timeout=90)
        assert mock.wait(30) == 0
    finally:
        if mock.poll() is None:
            mock.kill()
            mock.wait()
    assert stream.returncode == 0, stream.stderr
    stats = json.loads((tmp_path / "stats.json").read_text())
    assert stats["estimator"] == f"onnx:{DEFAULT_MODEL.name}"
    assert stats["frames"] > 60 and stats["poses"] == stats["frames"]  # 2 s at 60 Hz, a pose per frame
    assert json.loads((tmp_path / "mock.json").read_text())["sent"] == 180


def test_a_training_command_names_the_extra(core_venv, tmp_path):
    (tmp_path / "model.pt").write_bytes(b"")
    out = subprocess.run([str(core_venv / "bin" / "poseaug"), "transpose", "export-onnx", "--ckpt",
                          str(tmp_path / "model.pt"), "-o", str(tmp_path / "m.onnx")],
                         cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert out.returncode == 2
    assert out.stderr.strip().splitlines() == [
        "poseaug: error: torch is not installed; install it with: pip install 'poseaug-stream[train]'"]
