"""The shipped study's ``--quick`` profile end to end through the CLI: every arm and stage on
generated motion with tiny budgets, two runs at once. It checks the machinery, not the numbers."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
SHIPPED = REPO / "examples" / "experiment_bandai.toml"


@pytest.mark.slow
def test_quick_profile_runs_every_arm(tmp_path):
    out = tmp_path / "quick"
    cmd = [sys.executable, "-m", "poseaug_stream.cli", "experiment", "run", str(SHIPPED), "--quick", "-o", str(out),
           "--no-progress"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    results = json.loads((out / "results.json").read_text())
    keys = ["noaug", "jitter", "poseaugment-1x", "poseaugment-2x", "poseaugment-3x", "poseaugment-4x",
            "ours-opt-4x", "mvae-opt-4x"]
    assert [v["key"] for v in results["variants"]] == keys
    assert len(results["runs"]) == len(keys) * 2 and all(r["status"] == "done" for r in results["runs"])
    assert not results["failures"]
    for r in results["runs"]:
        assert all(0 < r["test"][m] < 1e3 for m in ("pos_cm", "ang_deg", "sip_deg")), r
    # copies of both decoders, with and without physics; stage 2 never fell back on a whole copy
    assert {s["key"] for s in results["sources"]} == {"augment/poseaugment", "physics/poseaugment",
                                                     "augment/mvae", "physics/mvae"}
    table = (out / "results.md").read_text()
    assert "| NoAug | 1x" in table and "| MVAE+opt 4x | 5x" in table
    assert (out / "error_vs_factor_test.png").read_bytes()[:4] == b"\x89PNG"
    # a second run of the same command trains nothing
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert again.returncode == 0 and "starting" not in again.stderr and "resuming" not in again.stderr
