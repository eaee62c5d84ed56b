"""``make demo`` / ``make test`` on a machine that lacks a prerequisite stop with one line saying
what to install, before anything half-happens (make runs against fakes; nothing is installed)."""

from __future__ import annotations

import shutil
import subprocess
import sys

import pytest

from tests.conftest import REPO_ROOT

MAKE = shutil.which("make")
pytestmark = pytest.mark.skipif(MAKE is None, reason="package missing: make")


def _make(tmp_path, *args: str, path: str) -> subprocess.CompletedProcess:
    return subprocess.run([MAKE, "-s", "-C", str(REPO_ROOT), *args], capture_output=True, text=True,
                          env={"PATH": path, "HOME": str(tmp_path)}, timeout=60)


def _ours(r: subprocess.CompletedProcess) -> str:
    """Our one line: stderr less what the tool itself printed first and make's "*** [target] Error" trailer."""
    lines = [line for line in r.stderr.splitlines() if not line.startswith("make: ***")]
    return lines[-1] if lines else ""


def test_no_usable_python_is_one_line(tmp_path):
    r = _make(tmp_path, "venv", f"VENV={tmp_path}/venv", f"PYTHON={tmp_path}/python3", path=str(tmp_path))
    assert r.returncode != 0 and not (tmp_path / "venv").exists()
    assert _ours(r) == (f"make: {tmp_path}/python3 is missing or older than Python 3.10: install Python >= 3.10 or run "
                        f"make PYTHON=python3.X")


def test_python_without_venv_names_the_debian_package(tmp_path):
    fake = tmp_path / "python3"  # a Python >= 3.10 whose venv module is missing (Debian without python3-venv)
    fake.write_text(f'#!/bin/sh\n[ "$1" = "-m" ] && {{ echo "ensurepip is not available" >&2; exit 1; }}\nexec {sys.executable} "$@"\n')
    fake.chmod(0o755)
    r = _make(tmp_path, "venv", f"VENV={tmp_path}/venv", f"PYTHON={fake}", path=str(tmp_path))
    assert r.returncode != 0 and not (tmp_path / "venv").exists()
    assert _ours(r) == (f"make: {fake} -m venv failed: on Debian/Ubuntu install python3-venv "
                                         "(as root: apt-get install -y python3-venv)")


def test_firmware_tests_without_cmake_or_compiler(tmp_path):
    r = _make(tmp_path, "test-firmware", path=str(tmp_path))
    assert r.returncode != 0
    assert _ours(r) == "make: cmake is missing: install it (Debian/Ubuntu, as root: apt-get install -y cmake)"
    (tmp_path / "cmake").write_text("#!/bin/sh\nexit 0\n")
    (tmp_path / "cmake").chmod(0o755)
    r = _make(tmp_path, "test-firmware", path=str(tmp_path))
    assert _ours(r) == "make: no C compiler (cc, gcc or clang): install one (Debian/Ubuntu, as root: apt-get install -y gcc)"
