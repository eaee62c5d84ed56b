"""The mock device on a real pty: what passes through, faults, commands, and both writers."""

from __future__ import annotations

import os
import time

import numpy as np
import pytest

from poseaug_stream.stream.mock import FaultConfig, FaultInjector, MockDevice, MockDeviceConfig, load_replay
from poseaug_stream.stream.pipeline import Pipeline
from poseaug_stream.stream.protocol import StreamDecoder, encode_imu_sequence
from poseaug_stream.stream.protocol.messages import (Ack, AckResult, Command, DeviceInfo, ImuSample, MsgType, Status,
                                                     encode_message)
from poseaug_stream.stream.protocol import framing
from poseaug_stream.stream.sources import ReconnectPolicy, SerialSource, SerialSourceConfig
from tests.mocks.pose_estimators import RecurrentDouble
from tests.stream.live_helpers import walk_imu

serial = pytest.importorskip("serial", reason="package missing: pyserial")


def _read(port, dec, until, timeout_s=5.0):
    frames = []
    end = time.monotonic() + timeout_s
    while time.monotonic() < end and not until(frames):
        frames += dec.feed(port.read(4096))
    return frames


def test_fault_injector_is_seeded_and_keeps_delimiters():
    imu = walk_imu(2.0)
    wire = encode_imu_sequence(imu)
    size = len(wire) // imu.num_frames
    frames = [wire[i:i + size] for i in range(0, len(wire), size)]
    runs = []
    for _ in range(2):
        inj = FaultInjector(FaultConfig(drop=0.1, corrupt=0.01, seed=7))
        runs.append([inj.frame(f, last=(i == len(frames) - 1)) for i, f in enumerate(frames)])
    assert runs[0] == runs[1]
    out = runs[0]
    assert out[-1] == frames[-1]  # the last frame is never faulted
    dropped = sum(o is None for o in out)
    corrupted = [(o, f) for o, f in zip(out, frames) if o is not None and o != f]
    assert 0 < dropped < 30 and corrupted
    assert inj.stats.dropped == dropped and inj.stats.corrupted_frames == len(corrupted)
    assert sum(sum(a != b for a, b in zip(o, f)) for o, f in corrupted) == inj.stats.corrupted_bytes
    assert all(o[-1] == 0 for o, _ in corrupted)
    dec = StreamDecoder()
    got = dec.feed(b"".join(o for o in out if o is not None))
    # every frame is received or counted, from the first one that got through
    assert len(got) + dec.stats.dropped_frames == len(frames) - got[0].seq
    assert dec.stats.crc_errors + dec.stats.cobs_errors + dec.stats.length_errors >= len(corrupted)
    with pytest.raises(ValueError):
        FaultConfig(drop=1.5)


def test_frames_pass_through_the_pty_unchanged_and_paced(tmp_path):
    imu = walk_imu(1.0)
    link = str(tmp_path / "tty")
    dev = MockDevice(imu, MockDeviceConfig(link=link, speed=4.0, status_every_s=0.25, linger_s=0.2))
    dev.open()
    assert os.path.islink(link)
    port = serial.Serial(link, timeout=0.05)  # open first: opening flushes input
    dev.start()
    try:
        t0 = time.monotonic()
        frames = _read(port, StreamDecoder(), lambda fr: sum(isinstance(f, ImuSample) for f in fr) >= imu.num_frames)
        elapsed = time.monotonic() - t0
    finally:
        dev.join(5)
        port.close()
    assert isinstance(frames[0], DeviceInfo) and frames[0].sensor_count == 6 and frames[0].sample_rate_hz == 60
    samples = [f for f in frames if isinstance(f, ImuSample)]
    assert len(samples) == imu.num_frames and elapsed >= (imu.num_frames - 1) / 60 / 4 * 0.9
    assert [s.timestamp_us for s in samples] == [round(i * 1e6 / 60) for i in range(imu.num_frames)]
    seqs = [f.seq for f in frames]
    assert seqs == list(range(seqs[0], seqs[0] + len(seqs)))  # control frames share the counter
    assert any(isinstance(f, Status) for f in frames)
    ref = StreamDecoder().feed(encode_imu_sequence(imu))
    np.testing.assert_array_equal(np.stack([s.quat_wxyz for s in samples]), np.stack([r.quat_wxyz for r in ref]))
    st = dev.stats
    assert st.generated == st.written == imu.num_frames and st.finished
    assert not os.path.lexists(link)  # the link goes away with the device


def test_commands_are_acked_including_resends(tmp_path):
    imu = walk_imu(2.0)
    link = str(tmp_path / "tty")
    dev = MockDevice(imu, MockDeviceConfig(link=link, speed=1.0, status_every_s=0))
    dev.open()
    port = serial.Serial(link, timeout=0.02)
    dev.start()
    dec = StreamDecoder()
    acks = lambda fr: [f for f in fr if isinstance(f, Ack)]  # noqa: E731
    try:
        get_info = encode_message(Command(seq=7, timestamp_us=0, kind=MsgType.CMD_GET_INFO))
        port.write(get_info + get_info)  # a resend keeps its seq: answered again
        port.write(encode_message(Command(seq=8, timestamp_us=0, kind=MsgType.CMD_SET_RATE, rate_hz=0)))
        port.write(framing.encode_frame(0x1E, 9, 0, b""))  # a command this device does not know
        got = _read(port, dec, lambda fr: len(acks(fr)) >= 4)
        assert [(a.acked_seq, a.result) for a in acks(got)] == [
            (7, AckResult.OK), (7, AckResult.OK), (8, AckResult.BAD_ARGUMENT), (9, AckResult.UNKNOWN_COMMAND)]
        assert sum(isinstance(f, DeviceInfo) for f in got) >= 3  # at attach + one per get_info
        port.write(encode_message(Command(seq=10, timestamp_us=0, kind=MsgType.CMD_STOP)))
        _read(port, dec, lambda fr: any(isinstance(f, Ack) and f.acked_seq == 10 for f in fr))
        time.sleep(0.05)
        port.reset_input_buffer()
        quiet = _read(port, dec, lambda fr: False, timeout_s=0.2)
        assert not any(isinstance(f, ImuSample) for f in quiet)
        port.write(encode_message(Command(seq=11, timestamp_us=0, kind=MsgType.CMD_START)))
        again = _read(port, dec, lambda fr: sum(isinstance(f, ImuSample) for f in fr) >= 3)
        assert sum(isinstance(f, ImuSample) for f in again) >= 3
    finally:
        dev.stop()
        dev.join(5)
        port.close()


def test_accounting_is_exact_with_drops_corruption_jitter_and_a_disconnect(tmp_path):
    """received + counted drops = sent, through a pty, a real serial source and the pipeline."""
    imu = walk_imu(10.0)
    link = str(tmp_path / "tty")
    # unplugged at 3 s of device time for 0.15 s of wall time (1.5 s of data at x10), plus the
    # host's reconnect delay: the device is back well before its last frame
    faults = FaultConfig(drop=0.03, corrupt=0.002, jitter_ms=2.0, disconnect_at_s=(3.0,), disconnect_for_s=0.15, seed=3)
    dev = MockDevice(imu, MockDeviceConfig(link=link, speed=10.0, faults=faults, linger_s=0.3))
    dev.open()
    dev.start()
    src = SerialSource(SerialSourceConfig(link, reconnect=ReconnectPolicy(connect_timeout_s=5.0)))
    pipe = Pipeline(src, RecurrentDouble())
    pipe.run(seconds=20, stop=lambda: not dev._thread.is_alive() and not src.link_up)
    dev.join(5)
    s, d = pipe.stats_json(), dev.stats
    assert d.finished and d.disconnects == 1 and d.dropped > 0 and d.corrupted_frames > 0
    assert s["frames"] + s["dropped"] == d.generated == imu.num_frames
    assert s["frames"] == d.written - d.corrupted_frames
    errors = s["crc_errors"] + s["cobs_errors"] + s["length_errors"] + s["torn_frames"]
    assert errors >= d.corrupted_frames
    assert s["reconnects"] == 1 and s["disconnected_s"] > 0.1 and d.lost_unplugged > 0
    assert s["poses"] == s["frames"] + s["filled"]


def test_c_virtual_device_is_a_second_independent_writer(tmp_path):
    from poseaug_stream.stream.mock import VirtualDeviceProcess, find_virtual_device
    from poseaug_stream.stream.protocol.recording import recording_from_imu_sequence, save_recording

    binary = find_virtual_device()
    if binary is None:
        from tests.firmware.c_build import build_c_tools, c_compiler

        if c_compiler() is None:
            pytest.skip("no C compiler: the C virtual_device cannot be built")
        binary = build_c_tools()["virtual_device"]
    imu = walk_imu(2.0)
    save_recording(tmp_path / "rec.pimu", recording_from_imu_sequence(imu))
    outs = []
    from poseaug_stream.stream.sinks import CallbackSink

    with VirtualDeviceProcess(tmp_path / "rec.pimu", link=str(tmp_path / "tty"), binary=binary, speed=4.0) as vd:
        src = SerialSource(SerialSourceConfig(str(tmp_path / "tty"), reconnect=ReconnectPolicy(connect_timeout_s=5)))
        pipe = Pipeline(src, RecurrentDouble(), sinks=[CallbackSink(outs.append)])
        pipe.run(seconds=10, max_frames=imu.num_frames)
        assert vd.wait(5) == 0
    s = pipe.stats_json()
    assert s["frames"] == imu.num_frames and s["dropped"] == 0 and s["crc_errors"] == 0
    assert src.device_info is not None and src.device_info.device_id == 0x56444556  # "VDEV"
    # the C writer's frames decode to what the Python writer would send
    ref = StreamDecoder().feed(encode_imu_sequence(imu))
    np.testing.assert_array_equal(np.stack([o.sample.quat_wxyz for o in outs]), np.stack([r.quat_wxyz for r in ref]))


def test_load_replay_accepts_every_imu_file(tmp_path):
    from poseaug_stream.imu.frames import sensor_specific_force_to_global_free_acc
    from poseaug_stream.data.imu_sequence import ImuSequence, save_imu
    from poseaug_stream.stream.protocol.recording import recording_from_imu_sequence, save_recording

    imu = walk_imu(1.0)
    save_imu(tmp_path / "s.npz", imu)
    glob = ImuSequence(imu.ori, sensor_specific_force_to_global_free_acc(imu.acc_m_s2, imu.ori), imu.fps, "global",
                       imu.sites)
    save_imu(tmp_path / "g.npz", glob)
    save_recording(tmp_path / "r.pimu", recording_from_imu_sequence(imu))
    (tmp_path / "c.bin").write_bytes(encode_imu_sequence(imu))
    for name in ("s.npz", "g.npz", "r.pimu", "c.bin"):
        got = load_replay(tmp_path / name)
        assert got.frame == "sensor" and got.sites == imu.sites and got.num_frames == imu.num_frames
        np.testing.assert_allclose(got.acc_m_s2, imu.acc_m_s2, atol=0.01)


def test_module_entry_point_refuses_option_prefixes(capsys):
    from poseaug_stream.stream.mock.cli import main as mock_main

    with pytest.raises(SystemExit) as exc:
        mock_main(["--replay", "x.npz", "--link", "/tmp/x", "--loop", "2"])  # --loops, abbreviated
    assert exc.value.code == 2 and "unrecognized arguments: --loop" in capsys.readouterr().err


def test_session_harness_passes_every_fault_to_the_device_process(tmp_path):
    import argparse

    from poseaug_stream.stream.mock.cli import add_arguments
    from poseaug_stream.stream.mock.harness import _device_command

    faults = FaultConfig(drop=0.01, corrupt=0.001, jitter_ms=2.0, disconnect_at_s=(3.0, 5.0), disconnect_for_s=0.5,
                         drop_commands=3, seed=9)
    cmd = _device_command(tmp_path / "s.npz", "/tmp/x", tmp_path / "d.json", 2.0, "python", faults, 1)
    assert cmd[1:3] == ["-m", "poseaug_stream.stream.mock"]
    p = argparse.ArgumentParser()
    add_arguments(p)
    a = p.parse_args(cmd[3:])
    got = FaultConfig(drop=a.drop, corrupt=a.corrupt, jitter_ms=a.jitter_ms, disconnect_at_s=tuple(a.disconnect_at),
                      disconnect_for_s=a.disconnect_for, drop_commands=a.drop_commands, seed=a.seed)
    assert got == faults
