"""Install profiles: the extras table matches pyproject.toml, and a command that needs a missing
extra ends with one line naming it (exit 2), in a process where that package cannot be imported."""

from __future__ import annotations

import re
import subprocess
import sys

import pytest

from poseaug_stream.data.motion import save_motion
from poseaug_stream.errors import MissingExtraError
from poseaug_stream.utils.extras import EXTRA_OF_MODULE, missing_extra
from tests.conftest import REPO_ROOT
from tests.stream.live_helpers import tpose_motion

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

PROJECT = tomllib.loads((REPO_ROOT / "pyproject.toml").read_text())["project"]


def _name(requirement: str) -> str:
    return re.split(r"[\s<>=!~;\[]", requirement, maxsplit=1)[0].lower()


def test_the_table_is_the_extras_of_pyproject():
    extras = PROJECT["optional-dependencies"]
    listed = {(_name(r), extra) for extra, reqs in extras.items() if extra not in ("dev", "all") for r in reqs}
    assert set(EXTRA_OF_MODULE.values()) == listed
    core = {_name(r) for r in PROJECT["dependencies"]}
    assert core == {"numpy", "scipy", "onnxruntime", "pyserial", "hidapi", "tqdm", "tomli"}
    assert not core & {package for package, _ in EXTRA_OF_MODULE.values()}
    # `all` (what the Makefile installs) is every other extra, by the package's own name
    (everything,) = extras["all"]
    assert everything.startswith(f"{PROJECT['name']}[")
    assert set(everything[len(PROJECT["name"]) + 1:-1].split(",")) == set(extras) - {"all"}
    assert "EXTRAS ?= all\n" in (REPO_ROOT / "Makefile").read_text()


def test_only_a_missing_package_of_an_extra_is_converted(monkeypatch):
    monkeypatch.setattr("poseaug_stream.utils.extras._installed", lambda top: top != "torch")
    err = missing_extra(ModuleNotFoundError("No module named 'torch'", name="torch"))
    assert isinstance(err, MissingExtraError)
    assert str(err) == "torch is not installed; install it with: pip install 'poseaug-stream[train]'"
    assert str(missing_extra(ModuleNotFoundError(name="torch.nn"))).endswith("[train]'")
    # an installed package's missing submodule is a broken install, not a missing extra
    assert missing_extra(ModuleNotFoundError(name="pinocchio.nope")) is None
    # not ours, no name, or another kind of ImportError
    assert missing_extra(ModuleNotFoundError(name="yaml")) is None
    assert missing_extra(ModuleNotFoundError("x")) is None
    assert missing_extra(ImportError("cannot import name 'x'", name="torch")) is None


_BLOCKED_CLI = """
import sys
BLOCK = sys.argv[1].split(",")
class _Block:
    @staticmethod
    def find_spec(name, path=None, target=None):
        if any(name == b or name.startswith(b + ".") for b in BLOCK):
            raise ModuleNotFoundError(f"No module named {name!r} (blocked by the test)", name=name)
        return None
sys.meta_path.insert(0, _Block)
from poseaug_stream.cli import main
sys.exit(main(sys.argv[2:]))
"""


def _run_without(blocked: str, *argv: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", _BLOCKED_CLI, blocked, *argv], cwd=REPO_ROOT,
                          capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("blocked, extra, package, argv", [
    ("torch", "train", "torch", ["transpose", "export-onnx", "--ckpt", "{tmp}/model.pt", "-o", "{tmp}/m.onnx"]),
    ("torch", "train", "torch", ["augment", "--vae", "{tmp}/model.pt", "--input", "{tmp}/walk.npz", "-o", "{tmp}/a"]),
    ("matplotlib", "plot", "matplotlib", ["plot", "motion", "{tmp}/walk.npz", "-o", "{tmp}/walk.png"]),
    ("pinocchio,proxsuite", "physics", "pin", ["physics", "optimize", "{tmp}/walk.npz", "-o", "{tmp}/phys.npz"]),
])
def test_a_command_of_a_missing_extra_is_one_line_and_exit_2(tmp_path, blocked, extra, package, argv):
    save_motion(tmp_path / "walk.npz", tpose_motion(1.0))
    (tmp_path / "model.pt").write_bytes(b"")
    out = _run_without(blocked, *[a.format(tmp=tmp_path) for a in argv])
    assert out.returncode == 2, out.stderr
    assert out.stderr.strip().splitlines() == [
        f"poseaug: error: {package} is not installed; install it with: pip install 'poseaug-stream[{extra}]'"]


def test_another_missing_module_is_not_an_install_hint(tmp_path):
    """A module of our own (or of no extra) that fails to import is a bug: its traceback stays whole."""
    save_motion(tmp_path / "walk.npz", tpose_motion(1.0))
    out = _run_without("poseaug_stream.imu.synth", "imu", "synth", str(tmp_path / "walk.npz"),
                       "-o", str(tmp_path / "i.npz"))
    assert out.returncode == 1
    assert "ModuleNotFoundError: No module named 'poseaug_stream.imu.synth'" in out.stderr
    assert "Traceback" in out.stderr and "poseaug: error" not in out.stderr
