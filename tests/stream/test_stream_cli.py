"""``poseaug mock-device`` and ``poseaug stream``: the CLI contract end to end."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from poseaug_stream.cli import main
from poseaug_stream.data.imu_sequence import save_imu
from tests.stream.live_helpers import walk_imu

REPO = Path(__file__).resolve().parents[2]
STATS_KEYS = {"frames", "dropped", "crc_errors", "latency_p50_ms", "latency_p99_ms", "reconnects"}


def _wait_for(path: Path, timeout_s: float = 20.0) -> None:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end and not path.is_symlink():
        time.sleep(0.02)
    assert path.is_symlink(), "the mock device did not create its link"


def test_mock_device_and_stream_commands(tmp_path):
    imu = walk_imu(4.0)
    save_imu(tmp_path / "imu.npz", imu)
    link = tmp_path / "tty"
    mock = subprocess.Popen(
        [sys.executable, "-m", "poseaug_stream.cli", "mock-device", "--replay", str(tmp_path / "imu.npz"),
         "--link", str(link), "--speed", "4", "--drop", "0.02", "--corrupt", "0.0005", "--seed", "1",
         "--stats-json", str(tmp_path / "mock.json")], cwd=REPO, stderr=subprocess.PIPE, text=True)
    try:
        _wait_for(link)
        udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        udp.bind(("127.0.0.1", 0))
        code = main(["stream", "--serial", str(link), "--model", "none", "--record", str(tmp_path / "rec.npz"),
                     "--bvh", str(tmp_path / "rec.bvh"), "--stats-json", str(tmp_path / "stats.json"),
                     "--vmc", f"127.0.0.1:{udp.getsockname()[1]}", "--idle-exit", "1.0", "--seconds", "30", "--quiet"])
        udp.settimeout(1.0)
        got_vmc = udp.recv(65536)
        udp.close()
        assert mock.wait(10) == 0
    finally:
        if mock.poll() is None:
            mock.kill()
    assert code == 0 and got_vmc.startswith(b"#bundle")
    stats = json.loads((tmp_path / "stats.json").read_text())
    device = json.loads((tmp_path / "mock.json").read_text())
    assert STATS_KEYS <= set(stats)
    assert stats["frames"] + stats["dropped"] == device["sent"] == imu.num_frames
    # the per-stage breakdown: every stage, one count per frame received (gap fills are not frames)
    block = stats["latency_ms"]
    assert set(block) == {"total", "decode", "queue", "calibrate", "infer", "sinks"}
    assert {b["count"] for b in block.values()} == {stats["frames"]} and stats["poses"] > stats["frames"]
    assert stats["sink_thread"]["sinks"] == ["recorder", "vmc"] and stats["sink_thread"]["written"] == stats["poses"]
    assert stats["dropped"] >= device["dropped"] > 0
    assert (tmp_path / "rec.npz").is_file() and (tmp_path / "rec.raw").stat().st_size > 0
    assert (tmp_path / "rec.bvh").read_text().startswith("HIERARCHY")
    assert "sent" in mock.stderr.read()

    # the recording's raw bytes replay in-process through the same path
    code = main(["stream", "--replay", str(tmp_path / "rec.raw"), "--speed", "0", "--model", "none",
                 "--stats-json", str(tmp_path / "replay.json"), "--quiet"])
    again = json.loads((tmp_path / "replay.json").read_text())
    assert code == 0 and again["frames"] == stats["frames"] and again["dropped"] == stats["dropped"]


def test_stream_calibrates_and_saves_the_calibration(tmp_path, capsys):
    from poseaug_stream.data.procedural import generate_motion
    from poseaug_stream.stream.calibration import angle_deg, load_calibration
    from poseaug_stream.stream.mock.scenario import capture_session, inertial_frame, random_mounting

    session = capture_session([generate_motion("walk", seconds=1, seed=0)], random_mounting(9),
                              inertial_frame(45.0, "z"), seed=4)
    save_imu(tmp_path / "session.npz", session.imu)
    code = main(["stream", "--replay", str(tmp_path / "session.npz"), "--speed", "0", "--model", "none",
                 "--calibrate", str(tmp_path / "cal.json"), "--quiet"])
    assert code == 0
    cal = load_calibration(tmp_path / "cal.json")
    assert angle_deg(cal.r_sb, session.true_r_sb).max() < 1.0
    err = capsys.readouterr().err
    assert "Calibration 1/2" in err and "T-pose" in err and "calibration saved" in err


def test_bad_input_exits_with_code_2(tmp_path, capsys):
    assert main(["stream", "--serial", str(tmp_path / "nothing"), "--wait", "0", "--quiet"]) == 2
    assert "cannot open" in capsys.readouterr().err
    assert main(["stream", "--replay", str(tmp_path / "x.npz"), "--bvh", str(tmp_path / "x.bvh")]) == 2
    assert main(["stream", "--replay", str(tmp_path / "missing.npz"), "--quiet"]) == 2
    assert main(["stream", "--hid", "zz:yy", "--quiet"]) == 2
    assert main(["mock-device", "--replay", str(tmp_path / "missing.npz")]) == 2
    with pytest.raises(SystemExit):
        main(["stream"])  # a source is required


_BAD_NUMBERS = [
    (["stream", "--replay", "r.npz", "--speed", "-1"], "--speed", "must be >= 0, got -1"),
    (["stream", "--replay", "r.npz", "--seconds", "0"], "--seconds", "must be > 0, got 0"),
    (["stream", "--replay", "r.npz", "--seconds", "nan"], "--seconds", "must be > 0, got nan"),
    (["stream", "--replay", "r.npz", "--idle-exit", "-2"], "--idle-exit", "must be > 0, got -2"),
    (["stream", "--serial", "/dev/null", "--wait", "-1"], "--wait", "must be >= 0, got -1"),
    (["stream", "--serial", "/dev/null", "--baud", "0"], "--baud", "must be >= 1, got 0"),
    (["stream", "--serial", "/dev/null", "--baud", "fast"], "--baud", "expected an integer, got 'fast'"),
    (["stream", "--replay", "r.npz", "--view-port", "70000"], "--view-port", "must be in [1, 65535], got 70000"),
    (["stream", "--replay", "r.npz", "--bind", "my-laptop"], "--bind",
     "expected an IP address to listen on (127.0.0.1, 0.0.0.0, ::1), got 'my-laptop'"),
    (["mock-device", "--replay", "r.npz", "--speed", "0"], "--speed", "must be > 0, got 0"),
    (["mock-device", "--replay", "r.npz", "--rate", "5000"], "--rate", "must be in (0, 1000], got 5000"),
    (["mock-device", "--replay", "r.npz", "--loops", "-1"], "--loops", "must be >= 0, got -1"),
    (["mock-device", "--replay", "r.npz", "--seconds", "-1"], "--seconds", "must be > 0, got -1"),
    (["mock-device", "--replay", "r.npz", "--drop", "1.5"], "--drop", "must be in [0, 1), got 1.5"),
    (["mock-device", "--replay", "r.npz", "--corrupt", "nan"], "--corrupt", "must be in [0, 1), got nan"),
    (["mock-device", "--replay", "r.npz", "--jitter-ms", "-3"], "--jitter-ms", "must be >= 0, got -3"),
    (["mock-device", "--replay", "r.npz", "--disconnect-at", "-1"], "--disconnect-at", "must be >= 0, got -1"),
    (["mock-device", "--replay", "r.npz", "--disconnect-for", "0"], "--disconnect-for", "must be > 0, got 0"),
    (["mock-device", "--replay", "r.npz", "--clock-drift-ppm", "nan"], "--clock-drift-ppm",
     "must be in [-100000, 100000], got nan"),
    (["mock-device", "--replay", "r.npz", "--status-every", "-1"], "--status-every", "must be >= 0, got -1"),
    (["mock-device", "--replay", "r.npz", "--start-seq", "70000"], "--start-seq", "must be in [0, 65535], got 70000"),
    (["bench", "onnx", "--model", "m.onnx", "--warmup", "-1"], "--warmup", "must be >= 0, got -1"),
    (["bench", "onnx", "--model", "m.onnx", "--frames", "0"], "--frames", "must be >= 1, got 0"),
    (["bench", "onnx", "--model", "m.onnx", "--threads", "0"], "--threads", "must be >= 1, got 0"),
]


@pytest.mark.parametrize("argv, option, reason", _BAD_NUMBERS, ids=[f"{a[0]}{o}" for a, o, _ in _BAD_NUMBERS])
def test_bad_numeric_options_are_one_line_usage_errors(argv, option, reason, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    err = capsys.readouterr().err
    assert exc.value.code == 2 and "Traceback" not in err and err.startswith("usage: poseaug ")
    assert err.strip().splitlines()[-1].endswith(f"error: argument {option}: {reason}")


def _subcommand(parser, *names):
    import argparse

    for name in names:
        sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
        parser = sub.choices[name]
    return parser


@pytest.mark.parametrize("names", [("stream",), ("mock-device",), ("bench", "onnx")], ids=" ".join)
def test_every_option_has_help(names):
    from poseaug_stream.cli import build_parser

    p = _subcommand(build_parser(), *names)
    missing = [a.option_strings[-1] for a in p._actions if a.option_strings and not a.help]
    assert missing == []


def test_mock_device_rate_limit_matches_the_device():
    from poseaug_stream.stream.mock import cli, device

    assert cli.MAX_RATE_HZ == device.MAX_RATE_HZ
