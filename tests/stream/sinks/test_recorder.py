"""The recorder: round trip, raw bytes, BVH export, and a kill mid-recording leaves valid files."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from poseaug_stream.errors import InputError
from poseaug_stream.stream.pipeline import Pipeline
from poseaug_stream.stream.protocol import StreamDecoder, encode_imu_sequence
from poseaug_stream.stream.sinks import CallbackSink, Recorder, export_bvh, load_stream_recording
from poseaug_stream.stream.sinks.recorder import parts_dir, raw_path
from poseaug_stream.stream.sources import ReplaySource
from tests.mocks.pose_estimators import RecurrentDouble
from tests.stream.live_helpers import walk_imu

REPO = Path(__file__).resolve().parents[3]


def test_round_trip_raw_bytes_and_bvh(tmp_path):
    imu = walk_imu(3.0)
    wire = encode_imu_sequence(imu)
    size = len(wire) // imu.num_frames
    wire = b"".join(wire[i:i + size] for i in range(0, len(wire), size) if i // size not in (30, 31))
    outs = []
    rec = Recorder(tmp_path / "rec.npz", flush_interval_s=0.05)  # merges while recording too
    pipe = Pipeline(ReplaySource(wire, speed=4.0), RecurrentDouble(), sinks=[rec, CallbackSink(outs.append)])
    pipe.run()
    back = load_stream_recording(tmp_path / "rec.npz")
    assert back.num_frames == len(outs) == imu.num_frames and not parts_dir(tmp_path / "rec.npz").exists()
    assert rec.merges >= 5  # 15 segments of 0.05 s: merged during the capture, not only at close
    f = back.frames
    assert f["filled"].sum() == 2 and list(f["seq"][f["filled"]]) == [-1, -1]
    np.testing.assert_allclose(f["local_rot"], np.stack([o.pose.local_rot for o in outs]), atol=1e-6)
    np.testing.assert_array_equal(f["device_time_us"], [o.device_time_us for o in outs])
    assert back.sites == imu.sites and back.rate_hz == 60.0 and back.meta["estimator"] == "recurrent-double"
    assert back.meta["calibration"]["method"] == "identity"
    assert raw_path(tmp_path / "rec.npz").read_bytes() == wire  # the bytes as received
    seq = back.imu_sequence()
    assert seq.num_frames == imu.num_frames - 2 and seq.frame == "sensor"
    received = StreamDecoder().feed(wire)
    np.testing.assert_allclose(seq.acc_m_s2, np.stack([r.acc_m_s2 for r in received]), atol=1e-4)  # float32
    bvh = export_bvh(tmp_path / "rec.npz", tmp_path / "rec.bvh")
    text = bvh.read_text()
    assert text.startswith("HIERARCHY") and f"Frames: {imu.num_frames}" in text


def test_a_recording_without_poses_cannot_make_bvh(tmp_path):
    imu = walk_imu(1.0)
    Pipeline(ReplaySource.from_imu(imu, speed=0), None, sinks=[Recorder(tmp_path / "r.npz")]).run()
    rec = load_stream_recording(tmp_path / "r.npz")
    assert rec.num_frames == imu.num_frames and not rec.has_pose
    with pytest.raises(InputError, match="no poses"):
        rec.motion()
    (tmp_path / "x.npz").write_bytes(b"not a zip")
    with pytest.raises(InputError):
        load_stream_recording(tmp_path / "x.npz")


_RECORDING_SCRIPT = textwrap.dedent("""
    import sys
    sys.path.insert(0, {repo!r})
    from poseaug_stream.stream.pipeline import Pipeline
    from poseaug_stream.stream.sinks import Recorder, CallbackSink
    from poseaug_stream.stream.sources import ReplaySource
    from tests.stream.live_helpers import walk_imu

    imu = walk_imu(30.0)
    def progress(out):
        if out.seq % 30 == 0:
            print(out.seq, flush=True)
    rec = Recorder({path!r}, flush_interval_s=0.25, merge_budget=float(sys.argv[1]))
    Pipeline(ReplaySource.from_imu(imu, speed=2.0), None, sinks=[rec, CallbackSink(progress)]).run()
""")


@pytest.mark.parametrize("merge_budget", [0.0, 0.25])
def test_kill_mid_recording_leaves_a_valid_file(tmp_path, merge_budget):
    """SIGKILL while recording: the file on disk is valid and misses at most the last interval
    (with merge_budget=0, out.npz is empty and load_stream_recording adds the segments)."""
    path = tmp_path / "rec.npz"
    proc = subprocess.Popen([sys.executable, "-c", _RECORDING_SCRIPT.format(repo=str(REPO), path=str(path)),
                             str(merge_budget)], stdout=subprocess.PIPE, text=True)
    last_seen = -1
    t_end = time.monotonic() + 60
    while time.monotonic() < t_end:
        line = proc.stdout.readline()
        if not line:
            break
        last_seen = int(line)
        if last_seen >= 240:  # > 2 s of recording at x2: several segments (and merges)
            break
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(10)
    assert last_seen >= 240
    with np.load(path) as data:  # the main file alone is a complete npz
        assert str(data["format"]) == "poseaug_stream.stream_recording"
        main_frames = len(data["seq"])
    rec = load_stream_recording(path)  # main file + the segments the crash left
    # flushed every 0.25 s of wall time at 120 frames/s: at most ~30 frames (+ one in progress) lost
    assert rec.num_frames >= last_seen - 2 * 30
    if merge_budget:
        assert main_frames >= last_seen - 2 * 30  # out.npz alone holds them: merged at each boundary
    else:
        assert main_frames == 0
    seqs = rec.frames["seq"]
    assert list(seqs) == list(range(len(seqs)))  # no duplicates, nothing out of order
    assert raw_path(path).stat().st_size > 0


def test_sigkill_of_poseaug_stream_record_leaves_the_frames_in_out_npz(tmp_path):
    """The user's path: 'poseaug stream --record out.npz' killed with SIGKILL; out.npz (np.load,
    nothing else) holds every frame but those of the last 1-s interval."""
    from poseaug_stream.data.imu_sequence import save_imu

    save_imu(tmp_path / "imu.npz", walk_imu(30.0))
    out = tmp_path / "out.npz"
    proc = subprocess.Popen([sys.executable, "-m", "poseaug_stream.cli", "stream", "--replay", str(tmp_path / "imu.npz"),
                             "--speed", "2", "--model", "none", "--record", str(out), "--quiet"], cwd=REPO,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    first_seen = None  # when out.npz first held frames: >= 1 s after the first frame arrived
    try:
        t_end = time.monotonic() + 60
        frames = 0
        while time.monotonic() < t_end and frames < 300 and proc.poll() is None:
            time.sleep(0.05)
            try:
                with np.load(out) as data:
                    frames = len(data["seq"])
            except (OSError, ValueError, KeyError):
                continue  # not created yet
            if frames and first_seen is None:
                first_seen = time.monotonic()
        assert frames >= 300, proc.stderr.read() if proc.poll() is not None else "out.npz does not fill up"
        time.sleep(0.6)  # kill mid-interval
        killed_at = time.monotonic()
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(10)
    with np.load(out) as data:
        assert str(data["format"]) == "poseaug_stream.stream_recording"
        seqs = data["seq"]
    # frames that had arrived by the kill: >= 120/s since first_seen (which was after the first frame)
    arrived = 120 * (killed_at - first_seen)
    # one merge per 1-s segment: out.npz lags by at most one interval (120 frames) and a bit
    assert len(seqs) >= arrived - 130
    assert list(seqs) == list(range(len(seqs)))
    assert load_stream_recording(out).num_frames >= len(seqs)


def test_merge_budget_is_validated(tmp_path):
    for bad in (-0.1, 1.0, float("nan")):
        with pytest.raises(ValueError, match="merge_budget"):
            Recorder(tmp_path / "r.npz", merge_budget=bad)


def test_streaming_npz_writer_matches_np_savez(tmp_path):
    from poseaug_stream.stream.sinks.recorder import _MERGE_CHUNK_BYTES, _save_npz_streaming

    rng = np.random.default_rng(0)
    arrays = {"format": np.array("poseaug_stream.stream_recording"), "n": np.array(7), "empty": np.zeros((0, 6, 4)),
              "big": rng.random((_MERGE_CHUNK_BYTES // 8 + 123, 3)).astype(np.float32),
              "fortran": np.asfortranarray(rng.random((4, 5))), "flags": np.array([True, False])}
    _save_npz_streaming(tmp_path / "a.npz", arrays)
    np.savez(tmp_path / "b.npz", **arrays)
    assert (tmp_path / "a.npz").stat().st_size == (tmp_path / "b.npz").stat().st_size
    with np.load(tmp_path / "a.npz") as data:
        assert sorted(data.files) == sorted(arrays)
        for k, v in arrays.items():
            assert data[k].dtype == v.dtype and data[k].shape == v.shape
            np.testing.assert_array_equal(data[k], v)
