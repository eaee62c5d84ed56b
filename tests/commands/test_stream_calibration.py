"""``poseaug stream --calibrate`` against the pty mock device: the documented replay recipe
calibrates on a captured clip, and a calibration that never finishes exits 2 with one line."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from poseaug_stream.cli import main
from poseaug_stream.data.imu_sequence import load_imu, save_imu
from poseaug_stream.stream.calibration import angle_deg, load_calibration
from poseaug_stream.stream.sinks.recorder import load_stream_recording
from tests.stream.live_helpers import walk_imu

REPO = Path(__file__).resolve().parents[2]
BANDAI_CLIP = "bandai_namco_ds1/dataset-1_walk_normal_001.bvh"
# Realistic noise (BMI160 figures) moves the recovered offsets by a few tenths of a degree.
MOUNTING_TOL_DEG = 1.0


def _mock_device(imu_path: Path, link: Path, speed: float) -> subprocess.Popen:
    proc = subprocess.Popen([sys.executable, "-m", "poseaug_stream.cli", "mock-device", "--replay", str(imu_path),
                             "--link", str(link), "--speed", str(speed)], cwd=REPO, stderr=subprocess.PIPE, text=True)
    end = time.monotonic() + 20.0
    while time.monotonic() < end and not link.is_symlink() and proc.poll() is None:
        time.sleep(0.02)
    assert link.is_symlink(), "the mock device did not create its link"
    return proc


def _stream(imu_path: Path, tmp_path: Path, speed: float, *extra: str) -> int:
    link = tmp_path / "tty"
    dev = _mock_device(imu_path, link, speed)
    try:
        code = main(["stream", "--serial", str(link), "--model", "none", "--calibrate", str(tmp_path / "cal.json"),
                     "--record", str(tmp_path / "out.npz"), "--stats-json", str(tmp_path / "stats.json"),
                     "--idle-exit", "1.0", "--seconds", "60", "--quiet", *extra])
        assert dev.wait(20) == 0
    finally:
        if dev.poll() is None:
            dev.kill()
        dev.stderr.close()
    return code


def test_replay_recipe_calibrates_on_a_captured_clip(shared_mocap, tmp_path, capsys):
    bvh = shared_mocap / BANDAI_CLIP
    if not bvh.is_file():
        pytest.skip(f"shared data not present: {bvh}")
    clip, imu_path = tmp_path / "clip.npz", tmp_path / "imu.npz"
    assert main(["motion", "import", str(bvh), "-o", str(clip)]) == 0
    assert main(["imu", "synth", str(clip), "-o", str(imu_path), "--noise", "realistic", "--frame", "sensor",
                 "--mounting-deg", "40", "--seed", "5"]) == 0
    imu = load_imu(imu_path)
    assert _stream(imu_path, tmp_path, 8.0) == 0
    err = capsys.readouterr().err
    assert "calibrated (largest acceleration offset" in err and "moved too much" not in err
    cal = load_calibration(tmp_path / "cal.json")
    errors = angle_deg(cal.r_sb, np.swapaxes(imu.mounting, -1, -2))
    assert errors.max() < MOUNTING_TOL_DEG, errors
    assert float(angle_deg(cal.r_gi, np.eye(3))) < MOUNTING_TOL_DEG
    # poses start once calibrated: before the clip, from the T-pose on
    rec = load_stream_recording(tmp_path / "out.npz")
    first = int(round(rec.frames["device_time_us"][0] * imu.fps / 1e6))
    assert imu.segments[1][1] < first < imu.motion_start
    stats = json.loads((tmp_path / "stats.json").read_text())
    assert stats["calibration"] == "align+tpose" and stats["frames"] == imu.num_frames


def test_calibration_that_never_finishes_exits_2_with_one_line(tmp_path, capsys):
    imu_path = tmp_path / "walk.npz"
    save_imu(imu_path, walk_imu(7.0))  # walking from the first frame, no lead: step 1 is rejected
    assert _stream(imu_path, tmp_path, 4.0) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert any("moved too much: left_forearm turned" in line for line in err)
    last = err[-1]
    assert last.startswith("poseaug: error: calibration did not finish: the samples ended after ")
    assert "in step 1/2 (holding sensor 1 on the body axes), attempt 2; rejected once, last: left_forearm turned " in last
    assert "deg RMS (max 3)" in last
    assert ("stand still holding sensor 1 (left_forearm) with its axes on your body's (x left, y up, z forward) "
            "for 6 s, then stand still in a T-pose for 6 s") in last
    assert f"the raw frames are saved in {tmp_path / 'out.raw'}" in last
    # what was received is kept: every raw byte, a valid (empty) recording, the counters
    assert (tmp_path / "out.raw").stat().st_size > 420 * 60
    assert load_stream_recording(tmp_path / "out.npz").num_frames == 0
    stats = json.loads((tmp_path / "stats.json").read_text())
    assert stats["calibration"] is None and stats["frames"] == 420 and stats["poses"] == 0
    assert not (tmp_path / "cal.json").exists()
