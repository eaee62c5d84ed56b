"""``poseaug stream --serial`` on the emulated board, as on hardware: the live loop end to end with
the shipped ONNX model, and host commands that survive a firmware losing the first N of them
(or fail with one line naming ``cmd_start`` when it never answers)."""

from __future__ import annotations

import json
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from poseaug_stream.cli import main
from poseaug_stream.stream.inference import DEFAULT_MODEL
from poseaug_stream.stream.mock.firmware_table import motion_table_recording
from poseaug_stream.stream.mock.qemu import QemuDevice
from poseaug_stream.stream.pipeline import Pipeline
from poseaug_stream.stream.sinks.recorder import load_stream_recording
from poseaug_stream.stream.sources import ReconnectPolicy, SerialSource, SerialSourceConfig

pytest.importorskip("serial", reason="package missing: pyserial")
REPO = Path(__file__).resolve().parents[2]


def test_serial_source_resends_the_commands_the_firmware_lost(qemu_image, tmp_path):
    link = str(tmp_path / "tty")
    with QemuDevice(image=qemu_image, link=link, drop_commands=3) as dev:
        src = SerialSource(SerialSourceConfig(link, reconnect=ReconnectPolicy(connect_timeout_s=5.0)))
        pipe = Pipeline(src)
        pipe.run(seconds=10, max_frames=60)
        st = src.stats
        fw = dev.log.wait_for(lambda ev: ev["event"] == "command" and ev["result"] == 0 and ev["type"] == 0x14, 2.0)
    assert pipe.stats.frames == 60 and st.command_timeouts == 0 and src.commands.failed == []
    assert st.commands_sent == 2 and st.command_resends >= 3  # get_info, start, get_info lost; resends got through
    assert fw is not None and fw["commands_dropped"] == 3
    assert dev.log.counters()["commands"] == st.commands_sent + st.command_resends  # every frame sent came in
    assert src.device_info is not None and src.device_info.device_id == 0x554D4551  # "QEMU"


def test_stream_exits_2_naming_cmd_start_when_the_firmware_never_answers(qemu_image, tmp_path, capsys):
    link = str(tmp_path / "tty")
    with QemuDevice(image=qemu_image, link=link, drop_commands=1000) as dev:
        code = main(["stream", "--serial", link, "--model", "off", "--quiet", "--seconds", "20"])
        counters = dev.log.counters()
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert re.match(rf"poseaug: error: serial:{re.escape(link)}: cmd_start: no ack after 15 tries in 3\.\d s and no "
                    r"IMU sample: the device does not answer commands \(check the port and --baud", err[-1]), err[-1]
    assert counters["imu_sent"] == 0 and counters["commands_dropped"] == counters["commands"] >= 15 + 5


@pytest.mark.skipif(not DEFAULT_MODEL.is_file(), reason=f"shipped model missing: {DEFAULT_MODEL}")
def test_poseaug_stream_on_the_emulated_board_shows_frames_poses_and_counters(qemu_image, tmp_path):
    link, out = tmp_path / "tty", tmp_path / "rec.npz"
    mock = subprocess.Popen([sys.executable, "-m", "poseaug_stream.cli", "mock-device", "--qemu", "--qemu-image",
                             str(qemu_image), "--link", str(link), "--stats-json", str(tmp_path / "device.json")],
                            cwd=REPO, stderr=subprocess.PIPE, text=True)
    try:
        first = mock.stderr.readline()
        assert "firmware on QEMU mps2-an385" in first and link.is_symlink(), first
        r = subprocess.run([sys.executable, "-m", "poseaug_stream.cli", "stream", "--serial", str(link), "--seconds",
                            "5", "--record", str(out), "--stats-json", str(tmp_path / "stats.json"), "--quiet"],
                           cwd=REPO, capture_output=True, text=True, timeout=120)
        assert r.returncode == 0, r.stderr
        # the firmware reports its counters with each status frame (every second of its clock): give it
        # one more after the host stopped reading, so its count covers every frame the host got
        time.sleep(1.5)
        mock.send_signal(signal.SIGTERM)
        _, mock_err = mock.communicate(timeout=20)
    finally:
        if mock.poll() is None:
            mock.kill()
            mock.wait(5)
    assert mock.returncode == 0 and not link.exists()  # stopped on SIGTERM, link removed
    s = json.loads((tmp_path / "stats.json").read_text())
    summary = r.stderr.strip().splitlines()[-1]
    assert summary.startswith(f"stream: {s['frames']} frames, 0 dropped, 0 CRC errors, 0 reconnects, latency p50 ")
    assert 270 <= s["frames"] <= 310 and s["poses"] == s["frames"]  # 5 s at the firmware's 60 Hz
    assert s["dropped"] == s["crc_errors"] == s["cobs_errors"] == s["unaccounted"] == 0
    assert s["estimator"].startswith("onnx:") and s["calibration"] == "identity"
    assert 0 < s["latency_p50_ms"] <= s["latency_p99_ms"] < 100
    assert abs(s["rate_hz"] - 60) < 1.5  # paced in real time by the emulated board's clock
    src = s["source"]
    assert (src["commands_sent"], src["acks"], src["command_timeouts"]) == (2, 2 + src["command_resends"], 0)
    assert src["name"] == f"serial:{link}" and src["kind"] == "serial" and src["rate_hz"] == 60.0
    device = json.loads((tmp_path / "device.json").read_text())
    assert device["writer"] == "qemu" and device["sent"] >= s["frames"] and device["tx_dropped"] >= 0
    assert f"sent {device['sent']} IMU frames" in mock_err
    # the recording holds the poses and, as received, the firmware table's values row by row
    rec = load_stream_recording(out)
    assert rec.num_frames == s["poses"] and rec.has_pose
    table = motion_table_recording()
    rows = np.arange(rec.num_frames) % table.num_samples
    np.testing.assert_allclose(rec.frames["quat_wxyz"], table.quat_q14[rows] / 16384.0, atol=1e-6)
    np.testing.assert_allclose(rec.frames["acc_m_s2"], table.acc_raw[rows] / 200.0, atol=1e-5)
    assert np.isfinite(rec.frames["local_rot"]).all()
