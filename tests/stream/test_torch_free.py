"""The live side runs where torch is not installed: mock device, ``poseaug stream`` with the
shipped ONNX model, a replay, and the live session scoring, each in a process that cannot import torch.

Torch is made unimportable by a meta-path finder that raises ``ModuleNotFoundError`` (what a
core install without the training extra does). ``sys.modules['torch'] = None`` is not used: with
it, scipy's array-API helpers find the key ``torch`` and call ``getattr(None, "Tensor")``, an
error no real torch-less install has.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

from poseaug_stream.data.imu_sequence import save_imu
from poseaug_stream.stream.inference import DEFAULT_MODEL
from tests.stream.live_helpers import walk_imu

REPO = Path(__file__).resolve().parents[2]

pytest.importorskip("onnxruntime", reason="package missing: onnxruntime")
if not DEFAULT_MODEL.is_file():
    pytest.skip(f"shipped model missing: {DEFAULT_MODEL.name}", allow_module_level=True)

_NO_TORCH = """
import sys
class _NoTorch:
    @staticmethod
    def find_spec(name, path=None, target=None):
        if name == "torch" or name.startswith("torch."):
            raise ModuleNotFoundError(f"No module named {name!r} (blocked by the test)", name=name)
        return None
sys.meta_path.insert(0, _NoTorch)
"""

_RUN_CLI = _NO_TORCH + """
from poseaug_stream.cli import main
code = main(sys.argv[1:])
print("torch imported:", "torch" in sys.modules, file=sys.stderr)
sys.exit(code)
"""


def _cli(*argv: str) -> list[str]:
    return [sys.executable, "-c", _RUN_CLI, *argv]


def _wait_for(path: Path, proc: subprocess.Popen, timeout_s: float = 20.0) -> None:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end and not path.is_symlink() and proc.poll() is None:
        time.sleep(0.02)
    assert path.is_symlink(), f"the mock device did not create its link: {proc.stderr.read() if proc.poll() else ''}"


def test_the_blocker_really_blocks_torch():
    out = subprocess.run([sys.executable, "-c", _NO_TORCH + "import torch"], capture_output=True, text=True,
                         timeout=30)
    assert out.returncode == 1 and "No module named 'torch' (blocked by the test)" in out.stderr


def test_mock_device_and_stream_with_the_shipped_model_without_torch(tmp_path):
    save_imu(tmp_path / "imu.npz", walk_imu(3.0))
    link = tmp_path / "tty"
    mock = subprocess.Popen(_cli("mock-device", "--replay", str(tmp_path / "imu.npz"), "--link", str(link),
                                 "--stats-json", str(tmp_path / "mock.json")),
                            cwd=REPO, stderr=subprocess.PIPE, text=True)
    try:
        _wait_for(link, mock)
        stream = subprocess.run(_cli("stream", "--serial", str(link), "--seconds", "2",
                                     "--stats-json", str(tmp_path / "stats.json"), "--quiet"),
                                cwd=REPO, capture_output=True, text=True, timeout=60)
        assert mock.wait(20) == 0
    finally:
        if mock.poll() is None:
            mock.kill()
            mock.wait()
    mock_err = mock.stderr.read()
    assert stream.returncode == 0, stream.stderr
    assert "torch imported: False" in stream.stderr and "torch imported: False" in mock_err
    stats = json.loads((tmp_path / "stats.json").read_text())
    assert stats["estimator"] == f"onnx:{DEFAULT_MODEL.name}"
    assert stats["frames"] > 60 and stats["poses"] == stats["frames"]  # 2 s at 60 Hz, a pose per frame
    assert json.loads((tmp_path / "mock.json").read_text())["sent"] == 180


def test_replay_and_live_scoring_without_torch(tmp_path):
    save_imu(tmp_path / "imu.npz", walk_imu(2.0))
    out = subprocess.run(_cli("stream", "--replay", str(tmp_path / "imu.npz"), "--seconds", "1",
                              "--stats-json", str(tmp_path / "stats.json"), "--quiet"),
                         cwd=REPO, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert "torch imported: False" in out.stderr
    stats = json.loads((tmp_path / "stats.json").read_text())
    assert stats["estimator"] == f"onnx:{DEFAULT_MODEL.name}" and stats["poses"] == stats["frames"] > 30

    # what the demo's live scoring imports and computes (session_eval -> the numpy metrics)
    scoring = _NO_TORCH + """
import numpy as np
from poseaug_stream.stream.session_eval import LiveCollector
from poseaug_stream.body.metrics import sequence_errors
truth = np.tile(np.eye(3), (5, 24, 1, 1))
LiveCollector(truth, 60.0)
e = sequence_errors(truth, truth)
print(round(e["sip_deg"], 6), round(e["pos_cm"], 6), "torch" in sys.modules)
"""
    res = subprocess.run([sys.executable, "-c", scoring], cwd=REPO, capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    assert res.stdout.split() == ["0.0", "0.0", "False"]
