"""``poseaug protocol decode|vectors|encode`` through the real argparse layer."""

from __future__ import annotations

import argparse
import json

import numpy as np
import pytest

from poseaug_stream.commands import protocol as cmd
from poseaug_stream.errors import PoseaugError
from poseaug_stream.stream.protocol import framing
from poseaug_stream.stream.protocol.capture import decode_capture
from poseaug_stream.stream.protocol.hid import hid_reports
from poseaug_stream.stream.protocol.recording import load_recording
from poseaug_stream.stream.protocol.synthetic import synthetic_imu


def run(argv: list[str]) -> int:
    """Parse with only this command module registered (others may be mid-development)."""
    from poseaug_stream.cli import CommandGroups

    parser = argparse.ArgumentParser(prog="poseaug")
    groups = CommandGroups(parser.add_subparsers(dest="command", required=True))
    cmd.register(groups)
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except PoseaugError as exc:
        print(f"poseaug: error: {exc}")
        return 2


@pytest.fixture
def capture(tmp_path):
    """120 frames at 100 Hz with frames 10..12 missing and one bit flip in frame 50."""
    wire = synthetic_imu(120, rate_hz=100.0).wire_frames()
    bad = bytearray(wire[50])
    bad[30] ^= 0x01 if bad[30] != 0x01 else 0x02
    wire[50] = bytes(bad)
    path = tmp_path / "capture.bin"
    path.write_bytes(b"".join(w for i, w in enumerate(wire) if i not in (10, 11, 12)))
    return path


def test_decode_json(capture, capsys):
    assert run(["protocol", "decode", str(capture), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["imu_frames"] == 116 and info["sensors"] == 6 and info["site_ids"] == [0, 1, 2, 3, 4, 5]
    assert info["rate_hz"] == 100.0
    assert (info["dropped_frames"], info["seq_gaps"], info["crc_errors"], info["resyncs"]) == (4, 2, 1, 1)
    assert info["bytes"] == 117 * 146


def test_decode_text_streaming_and_hid(capture, tmp_path, capsys):
    assert run(["protocol", "decode", str(capture), "--streaming"]) == 0
    text = capsys.readouterr().out
    assert "116 frames x 6 sensors, rate 100 Hz" in text
    assert "gaps: 2 (4 frames dropped)" in text and "crc 1" in text
    hid = tmp_path / "capture.hid"
    hid.write_bytes(b"".join(hid_reports(capture.read_bytes())))
    assert run(["protocol", "decode", str(hid), "--hid", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["imu_frames"] == 116 and info["hid_bad_reports"] == 0


def test_decode_bad_input(tmp_path, capsys):
    assert run(["protocol", "decode", str(tmp_path / "missing.bin")]) == 2
    odd = tmp_path / "odd.hid"
    odd.write_bytes(bytes(65))
    assert run(["protocol", "decode", str(odd), "--hid"]) == 2
    assert "not a whole number" in capsys.readouterr().out
    empty = tmp_path / "empty.bin"
    empty.write_bytes(b"")
    assert run(["protocol", "decode", str(empty), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["frames"] == 0


def test_vectors_check_and_write(tmp_path, capsys):
    assert run(["protocol", "vectors", "--check"]) == 0
    assert "golden vectors OK" in capsys.readouterr().out
    assert run(["protocol", "vectors", "--write", str(tmp_path)]) == 0
    assert run(["protocol", "vectors", "--check", "--dir", str(tmp_path)]) == 0
    (tmp_path / "host_v1.bin").write_bytes(b"\x00" + (tmp_path / "host_v1.bin").read_bytes()[1:])
    assert run(["protocol", "vectors", "--check", "--dir", str(tmp_path)]) == 1
    assert "FAIL host_v1.bin" in capsys.readouterr().out


def test_encode_capture_and_recording(tmp_path, capsys):
    from poseaug_stream.body.rotations import axis_angle_to_matrix
    from poseaug_stream.data.imu_sequence import ImuSequence, save_imu

    rng = np.random.default_rng(0)
    imu = ImuSequence(ori=axis_angle_to_matrix(rng.normal(size=(50, 6, 3))), acc_m_s2=rng.normal(size=(50, 6, 3)),
                      fps=60.0, frame="sensor", sites=("left_forearm", "right_forearm", "left_lower_leg",
                                                       "right_lower_leg", "head", "pelvis"))
    src = tmp_path / "imu.npz"
    save_imu(src, imu)
    assert run(["protocol", "encode", str(src), "-o", str(tmp_path / "c.bin"), "--start-seq", "65500"]) == 0
    cap = decode_capture((tmp_path / "c.bin").read_bytes())
    assert cap.num_frames == 50 and cap.stats.seq_wraps == 1 and cap.gyro_rad_s is None
    assert run(["protocol", "encode", str(src), "-o", str(tmp_path / "r.pimu"), "--format", "recording"]) == 0
    rec = load_recording(tmp_path / "r.pimu")
    assert rec.num_samples == 50 and rec.rate_hz == 60.0 and rec.timestamps_us[1] == 16667
    save_imu(src, ImuSequence(ori=imu.ori, acc_m_s2=imu.acc_m_s2, fps=60.0, frame="global", sites=imu.sites))
    assert run(["protocol", "encode", str(src), "-o", str(tmp_path / "g.bin")]) == 2
    assert "frame" in capsys.readouterr().out


def test_registered_in_the_cli():
    from poseaug_stream import cli

    assert "poseaug_stream.commands.protocol" in cli.COMMAND_MODULES
    assert framing.MAX_WIRE_LEN == 256


@pytest.mark.parametrize("streaming", [False, True])
def test_decode_says_when_a_capture_is_empty_or_holds_no_frame(tmp_path, capsys, streaming):
    """rc 0 (an empty capture is a result, and scripts decoding many keep going) with one line on stderr."""
    extra = ["--streaming"] if streaming else []
    empty = tmp_path / "empty.bin"
    empty.write_bytes(b"")
    assert run(["protocol", "decode", str(empty), "--json", *extra]) == 0
    out, err = capsys.readouterr()
    assert json.loads(out)["frames"] == 0
    assert err.strip() == f"poseaug: note: {empty}: empty file (0 bytes), no frames"
    junk = tmp_path / "junk.bin"
    junk.write_bytes(b"\x05\x01\x02\x03\x04\x00" * 10)
    assert run(["protocol", "decode", str(junk), *extra]) == 0
    out, err = capsys.readouterr()
    assert "60 bytes, 0 frames" in out
    assert err.strip() == f"poseaug: note: {junk}: no valid frame in 60 bytes (10 chunks rejected)"
    good = tmp_path / "good.bin"
    good.write_bytes(synthetic_imu(3).wire())
    assert run(["protocol", "decode", str(good), *extra]) == 0
    assert capsys.readouterr().err == ""
