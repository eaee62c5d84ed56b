"""``--view`` / ``--rrd``: the rerun viewer is checked before anything loads, bound to loopback,
and a viewer that cannot be shown is one line on stderr, exit 2, never a traceback."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from poseaug_stream.cli import main
from poseaug_stream.data.imu_sequence import save_imu
from poseaug_stream.stream.pipeline import Pipeline
from poseaug_stream.stream.sinks import RerunSink
from poseaug_stream.stream.sinks.rerun_viewer import (ViewerError, check_viewer, find_viewer, has_display,
                                                      is_loopback, start_viewer)
from poseaug_stream.stream.sources import ReplaySource
from tests.mocks.pose_estimators import RecurrentDouble
from tests.stream.live_helpers import walk_imu

rr = pytest.importorskip("rerun", reason="package missing: rerun-sdk")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def listening_addresses(port: int) -> set[str]:
    """Local addresses with a TCP socket listening on ``port`` (from /proc/net/tcp and tcp6)."""
    out = set()
    for name, width in (("/proc/net/tcp", 8), ("/proc/net/tcp6", 32)):
        try:
            rows = Path(name).read_text().splitlines()[1:]
        except OSError:
            continue
        for row in rows:
            local, state = row.split()[1], row.split()[3]
            addr, p = local.split(":")
            if state != "0A" or int(p, 16) != port:
                continue
            if width == 8:
                out.add(socket.inet_ntop(socket.AF_INET, bytes.fromhex(addr)[::-1]))
            else:
                raw = b"".join(bytes.fromhex(addr[i:i + 8])[::-1] for i in range(0, 32, 8))
                out.add(socket.inet_ntop(socket.AF_INET6, raw))
    return out


@pytest.fixture
def no_model_load(monkeypatch):
    """Fail the test if the command gets as far as loading the pose model."""
    import poseaug_stream.stream.inference as inference

    def refuse(*a, **k):
        raise AssertionError("the model was loaded before the viewer was checked")

    monkeypatch.setattr(inference, "load_estimator", refuse)


@pytest.fixture
def imu_file(tmp_path):
    save_imu(tmp_path / "imu.npz", walk_imu(1.0))
    return tmp_path / "imu.npz"


def test_display_detection_and_loopback():
    if sys.platform.startswith("linux"):
        assert not has_display({}) and not has_display({"DISPLAY": ""})
        assert has_display({"DISPLAY": ":0"}) and has_display({"WAYLAND_DISPLAY": "wayland-0"})
    assert is_loopback("127.0.0.1") and is_loopback("::1") and is_loopback("localhost")
    assert not is_loopback("0.0.0.0") and not is_loopback("::") and not is_loopback("192.168.1.4")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="display detection differs off Linux")
def test_view_without_a_display_says_how_to_record_instead(monkeypatch, capsys, imu_file, no_model_load):
    for k in ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET"):
        monkeypatch.delenv(k, raising=False)
    t0 = time.monotonic()
    assert main(["stream", "--replay", str(imu_file), "--model", "none", "--quiet", "--view"]) == 2
    assert time.monotonic() - t0 < 2.0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("poseaug: error: --view: no display")
    assert "--rrd FILE" in err[0] and "--view web" in err[0] and "127.0.0.1" in err[0]


def test_view_without_the_viewer_binary_is_one_line(monkeypatch, tmp_path, capsys, imu_file, no_model_load):
    (tmp_path / "bin").mkdir()
    monkeypatch.setenv("PATH", str(tmp_path / "bin"))
    monkeypatch.setenv("DISPLAY", ":0")
    monkeypatch.setattr(sys, "executable", str(tmp_path / "bin" / "python"))
    assert find_viewer() is None
    assert main(["stream", "--replay", str(imu_file), "--model", "none", "--quiet", "--view"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "the rerun viewer ('rerun') is neither on PATH nor next to" in err[0]
    assert "pip install 'poseaug-stream[viz]'" in err[0] and "--rrd FILE" in err[0]


def test_the_viewer_is_found_next_to_the_interpreter(monkeypatch, tmp_path):
    (tmp_path / "bin").mkdir()
    fake = tmp_path / "bin" / "rerun"
    fake.write_text("#!/bin/sh\n")
    fake.chmod(0o755)
    monkeypatch.setattr(sys, "executable", str(tmp_path / "bin" / "python"))
    assert find_viewer({"PATH": str(tmp_path / "nothing")}) == str(fake)


@pytest.mark.skipif(find_viewer() is None, reason="the rerun viewer binary is not installed")
@pytest.mark.parametrize("bind, expected", [("127.0.0.1", {"127.0.0.1"}), ("0.0.0.0", {"0.0.0.0"})])
def test_web_viewer_listens_on_the_bind_address_only(bind, expected, tmp_path):
    grpc_port, web_port = _free_port(), _free_port()
    sink = RerunSink(view="web", bind=bind, port=grpc_port, web_port=web_port, save_path=tmp_path / "v.rrd")
    imu = walk_imu(0.5)
    pipe = Pipeline(ReplaySource.from_imu(imu, speed=0), RecurrentDouble(), sinks=[sink])
    proc = None
    for _ in pipe.poses():
        if proc is None:
            proc = sink.viewer.proc
            assert proc is not None and proc.poll() is None
            assert listening_addresses(grpc_port) == expected and listening_addresses(web_port) == expected
            assert sink.viewer.url == f"rerun+http://127.0.0.1:{grpc_port}/proxy"
    assert proc.wait(5) is not None  # web mode: the server stops with the capture
    assert listening_addresses(grpc_port) == set() and listening_addresses(web_port) == set()
    assert sink.frames_logged == imu.num_frames and (tmp_path / "v.rrd").stat().st_size > 5_000  # view + file


@pytest.mark.skipif(find_viewer() is None, reason="the rerun viewer binary is not installed")
@pytest.mark.skipif(os.path.exists("/tmp/.X11-unix/X97"), reason="an X server runs on :97")
def test_a_viewer_that_dies_at_start_is_reported_with_its_own_message(monkeypatch):
    monkeypatch.setenv("DISPLAY", ":97")  # named, but no X server behind it
    port = _free_port()
    t0 = time.monotonic()
    with pytest.raises(ViewerError, match=r"exited at start \(code 1\): .*X server"):
        start_viewer("native", port=port)
    assert time.monotonic() - t0 < 5.0
    assert listening_addresses(port) == set()


@pytest.mark.skipif(find_viewer() is None, reason="the rerun viewer binary is not installed")
def test_a_viewer_gone_mid_capture_does_not_end_in_a_traceback(caplog):
    sink = RerunSink(view="web", port=_free_port(), web_port=_free_port())
    outs = []
    imu = walk_imu(0.5)
    pipe = Pipeline(ReplaySource.from_imu(imu, speed=0), RecurrentDouble(), sinks=[sink])
    for out in pipe.poses():
        if not outs:
            sink.viewer.proc.kill()
            sink.viewer.proc.wait()
        outs.append(out)
    assert len(outs) == imu.num_frames and sink.frames_logged == imu.num_frames and not sink.is_open


def test_rrd_file_holds_every_frame_without_a_display(monkeypatch, tmp_path, imu_file, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    out = tmp_path / "view.rrd"
    assert main(["stream", "--replay", str(imu_file), "--speed", "0", "--model", "none", "--quiet",
                 "--rrd", str(out)]) == 0
    assert out.stat().st_size > 10_000
    binary = find_viewer()
    if binary is not None:
        stats = subprocess.run([binary, "rrd", "stats", str(out)], capture_output=True, text=True, timeout=60).stdout
        # 60 frames x (joints, bones, sensor axes) + 2 static rows (view coordinates, recording properties)
        assert "num_rows = 182" in stats


def test_check_refuses_unknown_modes():
    with pytest.raises(ViewerError, match="mode must be one of"):
        check_viewer("vr")
    with pytest.raises(ValueError):
        RerunSink(view="vr")
