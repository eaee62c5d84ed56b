"""What ``poseaug stream`` says for the faults docs/hardware.md troubleshoots: a missing sensor,
a clipped accelerometer, a port opened at the wrong baud rate (pty devices, a few seconds)."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import threading
import time
import tty
from pathlib import Path

import numpy as np
import pytest

from poseaug_stream.cli import main
from poseaug_stream.data.imu_sequence import save_imu
from tests.stream.live_helpers import walk_imu

REPO = Path(__file__).resolve().parents[2]


def _play(tmp_path: Path, replay: Path, *device_args: str) -> tuple[int, dict]:
    link = tmp_path / "tty"
    dev = subprocess.Popen([sys.executable, "-m", "poseaug_stream.cli", "mock-device", "--replay", str(replay),
                            "--link", str(link), *device_args], cwd=REPO, stderr=subprocess.DEVNULL)
    try:
        end = time.monotonic() + 20.0
        while time.monotonic() < end and not link.is_symlink():
            time.sleep(0.02)
        code = main(["stream", "--serial", str(link), "--model", "off", "--idle-exit", "1.0", "--seconds", "30",
                     "--stats-json", str(tmp_path / "stats.json"), "--quiet"])
        dev.wait(20)
    finally:
        if dev.poll() is None:
            dev.kill()
    return code, json.loads((tmp_path / "stats.json").read_text())


def test_clipped_accelerometer_is_said_and_counted(tmp_path, capsys, caplog):
    imu = walk_imu(3.0)
    imu.acc_m_s2[60:63, 3, 1] += 25 * 9.81  # a hard landing past the wire's +-163.8 m/s^2
    save_imu(tmp_path / "landing.npz", imu)
    code, stats = _play(tmp_path, tmp_path / "landing.npz", "--speed", "6")
    assert code == 0 and stats["sensor_flags"] == {"right_lower_leg": {"acc_clipped": 3}}
    assert "sensor 4 (right_lower_leg) accelerometer clipped" in caplog.text
    last = capsys.readouterr().err.splitlines()[-1]
    assert last == f"stream: sensor status: right_lower_leg acc clipped in 3 of {stats['frames']} samples"
    assert stats["frames"] + stats["dropped"] == 180


def test_missing_sensor_is_said_and_counted(tmp_path, capsys, caplog):
    from poseaug_stream.stream.mock.virtual_device import find_virtual_device
    from poseaug_stream.stream.protocol.recording import recording_from_imu_sequence, save_recording

    if find_virtual_device() is None:
        pytest.skip("the C virtual_device is not built (make test-firmware)")
    rec = recording_from_imu_sequence(walk_imu(1.0))
    rec.status[:, 4], rec.quat_q14[:, 4], rec.acc_raw[:, 4] = 0, [16384, 0, 0, 0], 0  # as the ESP32 example sends
    save_recording(tmp_path / "missing.pimu", rec)
    code, stats = _play(tmp_path, tmp_path / "missing.pimu", "--writer", "c")
    n = stats["frames"]  # the C writer may start before the host's first read: all but a frame or two
    assert code == 0 and n >= 55 and stats["sensor_flags"] == {"head": {"not_valid": n}}
    assert "sensor 5 (head) not valid (the sensor did not answer" in caplog.text
    assert capsys.readouterr().err.splitlines()[-1] == f"stream: sensor status: head not valid in {n} of {n} samples"


@pytest.mark.parametrize("seconds", [1.5, 4.5], ids=["before-start-gives-up", "start-never-acked"])
def test_wrong_baud_rate_says_what_to_check(tmp_path, capsys, seconds):
    """Within 3 s the run ends normally with the hint; after that the unanswered start is exit 2,
    still after the counters and the hint (docs/hardware.md quotes both)."""
    master, slave = os.openpty()
    tty.setraw(slave)
    link = tmp_path / "tty"
    link.symlink_to(os.ttyname(slave))
    stop = threading.Event()
    garbage = np.random.default_rng(0).integers(0, 256, 4096, dtype=np.uint8).tobytes()

    def send():  # what a UART at the wrong speed delivers: bytes, never a frame
        while not stop.is_set():
            os.write(master, garbage[:512])
            time.sleep(0.05)

    writer = threading.Thread(target=send, daemon=True)
    writer.start()
    try:
        code = main(["stream", "--serial", str(link), "--baud", "115200", "--model", "off", "--seconds", str(seconds),
                     "--quiet", "--stats-json", str(tmp_path / "stats.json")])
    finally:
        stop.set()
        writer.join()
        os.close(master)
        os.close(slave)
    err = capsys.readouterr().err.splitlines()
    assert json.loads((tmp_path / "stats.json").read_text())["frames"] == 0  # written either way
    if seconds > 3.0:
        assert code == 2
        assert err[-1].startswith("poseaug: error: serial:")
        # the elapsed time is measured: a loaded host gives up a poll or two late (3.1 s)
        assert re.search(r"cmd_start: no ack after 15 tries in 3\.[0-3] s and no IMU sample", err[-1]), err[-1]
        err = err[:-1]
    else:
        assert code == 0
    last = err[-1]
    assert last.startswith("stream: ") and "bytes received, no valid frame (" in last
    assert last.endswith("undecodable): not --protocol poseaug at --baud 115200? Devices send at 921600 for the "
                         "reference ESP32 build, 115200 for a BNO08x in UART-RVC mode, 9600 or 115200 for WitMotion")
