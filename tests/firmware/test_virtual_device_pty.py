"""End to end through a real pseudo-terminal: the C virtual device on one side, pyserial on the other.

The device writes to the pty master (as hardware drives the far end of a serial line) and the
host opens the slave path, like /dev/ttyUSB0. Every byte and frame must arrive unchanged.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
import tty

import numpy as np
import pytest

from poseaug_stream.stream.protocol.decoder import StreamDecoder
from poseaug_stream.stream.protocol.messages import (Ack, AckResult, Command, DeviceInfo, ImuSample, MsgType, Status,
                                                     encode_message)
from poseaug_stream.stream.protocol import framing
from poseaug_stream.stream.protocol.recording import recording_from_arrays, save_recording, virtual_device_output
from poseaug_stream.stream.protocol.synthetic import synthetic_imu

serial = pytest.importorskip("serial", reason="package missing: pyserial")


@pytest.fixture
def pty_pair():
    master, slave = os.openpty()
    tty.setraw(slave)  # no line discipline between device and host (CR/LF mapping, XON/XOFF, echo)
    yield master, os.ttyname(slave)
    for fd in (master, slave):
        try:
            os.close(fd)
        except OSError:
            pass


@pytest.fixture
def recording(tmp_path):
    syn = synthetic_imu(60, rate_hz=200.0, seed=3)
    rec = recording_from_arrays(syn.timestamp_us, syn.site_ids, syn.quat_wxyz, syn.acc_m_s2, syn.gyro_rad_s,
                                rate_hz=200.0)
    path = tmp_path / "rec.pimu"
    save_recording(path, rec)
    return rec, path


def read_until(port, dec: StreamDecoder, done, timeout_s: float = 5.0) -> list:
    frames = []
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        frames += dec.feed(port.read(4096))
        if done(frames):
            break
    return frames


def test_stream_arrives_byte_exact_at_the_recorded_rate(c_tools, pty_pair, recording):
    master, slave_path = pty_pair
    rec, path = recording
    expected = virtual_device_output(rec, start_seq=100)
    port = serial.Serial(slave_path, baudrate=921600, timeout=0.05)  # open first: open() flushes input
    try:
        t0 = time.monotonic()
        proc = subprocess.Popen([str(c_tools["virtual_device"]), "--fd", str(master), "--start-seq", "100", str(path)],
                                pass_fds=(master,), stderr=subprocess.PIPE)
        data = bytearray()
        while len(data) < len(expected) and time.monotonic() - t0 < 10:
            data += port.read(4096)
        elapsed = time.monotonic() - t0
        assert proc.wait(timeout=5) == 0
    finally:
        port.close()
    assert bytes(data) == expected
    assert elapsed >= 0.28  # 59 sample periods of 5 ms: paced, not dumped
    frames = StreamDecoder().feed(bytes(data))
    assert isinstance(frames[0], DeviceInfo) and frames[0].sample_rate_hz == 200 and frames[0].sensor_count == 6
    imu = frames[1:]
    assert len(imu) == 60 and [f.seq for f in imu] == list(range(101, 161))
    assert np.array_equal(np.stack([f.quat_wxyz for f in imu]) * 16384, rec.quat_q14)
    assert np.array_equal(np.rint(np.stack([f.acc_m_s2 for f in imu]) * 200), rec.acc_raw)
    assert np.array_equal(np.stack([f.gyro_rad_s for f in imu]) * 512, rec.gyro_raw)
    assert [f.timestamp_us for f in imu] == rec.timestamps_us.tolist()


def test_commands_and_acks_through_the_c_decoder(c_tools, pty_pair, recording):
    master, slave_path = pty_pair
    _, path = recording
    port = serial.Serial(slave_path, baudrate=921600, timeout=0.02)
    proc = subprocess.Popen([str(c_tools["virtual_device"]), "--fd", str(master), "--commands", "--status-every", "5",
                             "--no-info", str(path)], pass_fds=(master,), stderr=subprocess.PIPE)
    dec = StreamDecoder()
    seq = iter(range(1000))

    def send(kind, **kw):
        port.write(encode_message(Command(seq=next(seq), timestamp_us=0, kind=kind, **kw)))

    def acks(frames):
        return [f for f in frames if isinstance(f, Ack)]

    try:
        send(MsgType.CMD_GET_INFO)
        got = read_until(port, dec, lambda fr: any(isinstance(f, DeviceInfo) for f in fr))
        assert [(a.acked_type, a.acked_seq, a.result) for a in acks(got)] == [(MsgType.CMD_GET_INFO, 0, AckResult.OK)]
        assert not any(isinstance(f, ImuSample) for f in got)  # idle until started
        send(MsgType.CMD_SET_RATE, rate_hz=0)
        send(MsgType.CMD_SET_RATE, rate_hz=250)
        port.write(framing.encode_frame(MsgType.CMD_START, 99, 0, b"")[:-3] + b"\x01\x01\x00")  # CRC broken
        port.write(framing.encode_frame(0x1F, next(seq), 0, b""))  # a command this device does not know
        got = read_until(port, dec, lambda fr: len(acks(fr)) >= 3)
        assert [(a.acked_type, a.result) for a in acks(got)] == [
            (MsgType.CMD_SET_RATE, AckResult.BAD_ARGUMENT), (MsgType.CMD_SET_RATE, AckResult.OK),
            (0x1F, AckResult.UNKNOWN_COMMAND)]
        send(MsgType.CMD_START)
        got = read_until(port, dec, lambda fr: sum(isinstance(f, ImuSample) for f in fr) >= 12)
        assert acks(got)[0].acked_type == MsgType.CMD_START and acks(got)[0].result == AckResult.OK
        samples = [f for f in got if isinstance(f, ImuSample)]
        assert len(samples) >= 12 and samples[0].num_sensors == 6
        status = [f for f in got if isinstance(f, Status)]
        assert status and status[0].rx_crc_errors == 1  # the device counted the broken command
        send(MsgType.CMD_STOP)
        got = read_until(port, dec, lambda fr: bool(acks(fr)))
        stop_at = next(i for i, f in enumerate(got) if isinstance(f, Ack))
        assert got[stop_at].acked_type == MsgType.CMD_STOP
        after = read_until(port, dec, lambda fr: False, timeout_s=0.15)
        assert not any(isinstance(f, ImuSample) for f in got[stop_at + 1:] + after)
        assert dec.stats.crc_errors == 0 and dec.stats.dropped_frames == 0
    finally:
        proc.terminate()
        proc.wait(timeout=5)
        port.close()


def test_a_sped_up_device_keeps_the_rates_spacing_in_device_time(c_tools, pty_pair, recording):
    """--speed 4 with commands: frames come 4x faster, but the device clock runs 4x too, so the
    timestamps stay 1/rate apart (as a replay's recorded ones do): a host calibrating a sped-up
    replay measures seconds of stillness in device time."""
    master, slave_path = pty_pair
    _, path = recording
    port = serial.Serial(slave_path, baudrate=921600, timeout=0.02)
    proc = subprocess.Popen([str(c_tools["virtual_device"]), "--fd", str(master), "--commands", "--no-info",
                             "--speed", "4", "--loops", "0", str(path)], pass_fds=(master,), stderr=subprocess.PIPE)
    dec = StreamDecoder()
    try:
        port.write(encode_message(Command(seq=0, timestamp_us=0, kind=MsgType.CMD_START)))
        t0 = time.monotonic()
        got = read_until(port, dec, lambda fr: sum(isinstance(f, ImuSample) for f in fr) >= 400)
        wall_s = time.monotonic() - t0
    finally:
        proc.terminate()
        proc.wait(timeout=5)
        port.close()
    stamps = np.array([f.timestamp_us for f in got if isinstance(f, ImuSample)], dtype=np.int64)
    assert len(stamps) >= 400
    assert 4500 <= np.median(np.diff(stamps)) <= 5500  # 200 Hz in device time (1250 us if the clock were wall time)
    assert wall_s < 0.5 * len(stamps) / 200.0  # and the frames did come faster than real time


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_stops_within_a_second_of_a_signal_while_nobody_reads(c_tools, recording, sig):
    """--pty --loops 0 with no reader: the pty fills and write() blocks; a signal must still stop it."""
    _, path = recording
    proc = subprocess.Popen([str(c_tools["virtual_device"]), "--pty", "--loops", "0", "--speed", "1", str(path)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        # 200 Hz x ~130-byte frames fill the pty's few kB within a fraction of a second
        time.sleep(0.8)
        assert proc.poll() is None, "the device stopped on its own"
        t0 = time.monotonic()
        proc.send_signal(sig)
        code = proc.wait(timeout=3)
        elapsed = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    err = proc.stderr.read()
    assert code == 0 and elapsed < 1.0
    assert "virtual_device: pty /dev/pts/" in err and "virtual_device: sent " in err


def test_help_prints_the_usage_once_on_stdout(c_tools):
    r = subprocess.run([str(c_tools["virtual_device"]), "--help"], capture_output=True, text=True, timeout=5)
    assert r.returncode == 0 and r.stderr == ""
    assert r.stdout.startswith("usage: virtual_device ") and r.stdout.count("usage:") == 1
    assert "--loops N" in r.stdout and "--pty" in r.stdout and "SIGTERM" in r.stdout
