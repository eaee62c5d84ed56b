"""The device library running on an emulated Cortex-M3 (QEMU mps2-an385), talking over its UART
on a pty exactly as a board on a USB-serial adapter would: what the firmware says it sent is
what the host decodes, values equal the host encoder's for the same motion table, every command
is acknowledged, set_rate shows in the timestamps, stop stops. The image is the one
``make test-firmware`` builds (the fixture builds it when missing)."""

from __future__ import annotations

import re
import shutil
import subprocess

import numpy as np
import pytest

from poseaug_stream.stream.mock.firmware_table import motion_table_recording
from poseaug_stream.stream.mock.qemu import QemuDevice
from poseaug_stream.stream.protocol import StreamDecoder, framing
from poseaug_stream.stream.protocol.capture import encode_imu_raw
from poseaug_stream.stream.protocol.messages import (DEVICE_FLAG_HAS_GYRO, DEVICE_FLAG_STREAMING, STATUS_FLAG_STREAMING,
                                                     Ack, AckResult, DeviceInfo, ImuSample, MsgType, Status,
                                                     encode_message, Command)
from tests.firmware.c_build import C_DIR, FW_DIR
from tests.firmware.qemu_host import Host

pytest.importorskip("serial", reason="package missing: pyserial")

QEMU_DEVICE_ID = 0x554D4551  # "QEMU"


@pytest.fixture
def board(qemu_image, tmp_path):
    """(QemuDevice, Host) on a fresh boot."""
    dev = QemuDevice(image=qemu_image, link=str(tmp_path / "tty"))
    dev.start()
    host = Host(str(tmp_path / "tty"))
    try:
        yield dev, host
    finally:
        host.close()
        dev.stop()


def _ack_for(host: Host, seq: int) -> Ack | None:
    return next((a for a in host.of(Ack) if a.acked_seq == seq), None)


def _command(host: Host, kind: int, seq: int, timeout_s: float = 2.0, **kw) -> Ack:
    host.send(kind, seq, **kw)
    assert host.until(lambda: _ack_for(host, seq) is not None, timeout_s), f"no ack for {MsgType(kind).name} seq {seq}"
    return _ack_for(host, seq)


def _expected(samples: list[ImuSample], first_row: int = 0) -> list[ImuSample]:
    """What the host encoder sends for the same seqs, timestamps and table rows."""
    rec = motion_table_recording()
    rows = (first_row + np.arange(len(samples))) % rec.num_samples
    wire = encode_imu_raw(np.array([s.seq for s in samples]), np.array([s.timestamp_us for s in samples]),
                          rec.site_ids, rec.status[rows], rec.quat_q14[rows], rec.acc_raw[rows], rec.gyro_raw[rows])
    return StreamDecoder().feed(wire)


def _assert_same_samples(got: list[ImuSample], want: list[ImuSample]) -> None:
    assert len(got) == len(want)
    for name in ("site_ids", "status", "quat_wxyz", "acc_m_s2", "gyro_rad_s"):
        np.testing.assert_array_equal(np.stack([getattr(s, name) for s in got]),
                                      np.stack([getattr(s, name) for s in want]), err_msg=name)


def test_image_has_no_heap_or_float_and_fits_a_small_mcu(qemu_image, tmp_path):
    check = FW_DIR / "qemu" / "check_image.sh"
    r = subprocess.run(["sh", str(check), str(qemu_image)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    m = re.fullmatch(r"check_image: text=(\d+) data=(\d+) bss=(\d+) bytes \(motion table (\d+), code (\d+)\); "
                     r"no heap, no floating point\n", r.stdout)
    assert m, r.stdout
    text, data, bss, table, code = map(int, m.groups())
    rec = motion_table_recording()
    assert table == rec.num_samples * len(rec.site_ids) * 22  # 1 status + pad + 10 int16 per record
    assert code == text - table and 2000 < code < 16 * 1024  # library + application in 16 KB of flash
    assert bss < 16 * 1024 and data < 1024  # the linker script allows 64 KB of RAM (4 KB of it stack)
    # the check does catch a firmware using malloc and float (the library's own offender)
    bad = tmp_path / "bad.elf"
    subprocess.run(["arm-none-eabi-gcc", "-mcpu=cortex-m3", "-mthumb", "-mfloat-abi=soft", "-std=c99",
                    "-ffreestanding", "-Os", "--specs=nano.specs", "--specs=nosys.specs", "-nostartfiles",
                    "-Wl,-e,device_main", "-o", str(bad), str(C_DIR / "arm" / "bad_smoke.c")], check=True, timeout=60)
    r = subprocess.run(["sh", str(check), str(bad)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 1 and "malloc" in r.stderr and "__aeabi_f" in r.stderr and r.stdout == ""


def test_boots_idle_and_acks_every_command_as_the_protocol_says(board):
    dev, host = board
    boot = dev.log.wait_for(lambda ev: ev["event"] == "boot", 5.0)
    assert boot is not None and boot["table_samples"] == 240 and boot["sensors"] == 6 and boot["drop_commands"] == 0
    host.until(lambda: len(host.of(Status)) >= 1, 2.5)  # a heartbeat about once per second, idle
    st = host.of(Status)[0]
    assert not st.flags & STATUS_FLAG_STREAMING and st.battery_pct == 255 and st.tx_dropped == 0
    assert host.of(ImuSample) == []  # idle until cmd_start

    ack = _command(host, MsgType.CMD_GET_INFO, 10)
    assert (ack.acked_type, ack.result) == (MsgType.CMD_GET_INFO, AckResult.OK)
    host.until(lambda: any(f.seq > ack.seq for f in host.of(DeviceInfo)), 1.0)
    info = next(f for f in host.of(DeviceInfo) if f.seq > ack.seq)
    assert info.seq == ack.seq + 1  # "ack, then a device_info frame"
    assert (info.sensor_count, info.sample_rate_hz, info.max_rate_hz, info.device_id) == (6, 60, 200, QEMU_DEVICE_ID)
    assert info.site_ids == (0, 1, 2, 3, 4, 5) and info.flags == DEVICE_FLAG_HAS_GYRO
    assert (info.acc_range_g, info.gyro_range_dps) == (16, 2000)

    assert _command(host, MsgType.CMD_IDENTIFY, 11, duration_ms=300).result == AckResult.OK
    assert _command(host, MsgType.CMD_SET_RATE, 12, rate_hz=0).result == AckResult.BAD_ARGUMENT
    assert _command(host, MsgType.CMD_SET_RATE, 13, rate_hz=201).result == AckResult.BAD_ARGUMENT
    host.send_raw(framing.encode_frame(0x1E, 14, 0, b""))  # a command type this device does not know
    assert host.until(lambda: _ack_for(host, 14) is not None, 2.0)
    assert (_ack_for(host, 14).acked_type, _ack_for(host, 14).result) == (0x1E, AckResult.UNKNOWN_COMMAND)
    host.send_raw(framing.encode_frame(MsgType.CMD_SET_RATE, 15, 0, b"\x01"))  # rate_hz needs 2 bytes
    assert host.until(lambda: _ack_for(host, 15) is not None, 2.0)
    assert _ack_for(host, 15).result == AckResult.BAD_LENGTH
    # a command with a bad CRC is not answered, and counted in the next heartbeat
    bad = bytearray(framing.cobs_decode(encode_message(Command(seq=16, timestamp_us=0, kind=MsgType.CMD_START))[:-1]))
    bad[-1] ^= 0xFF
    host.send_raw(framing.cobs_encode(bytes(bad)) + b"\x00")
    n_status = len(host.of(Status))
    host.until(lambda: len(host.of(Status)) >= n_status + 2, 3.0)
    assert _ack_for(host, 16) is None and host.of(Status)[-1].rx_crc_errors == 1
    assert host.of(ImuSample) == []  # the corrupted start did not start anything

    assert _command(host, MsgType.CMD_START, 17).result == AckResult.OK
    assert _command(host, MsgType.CMD_START, 17).result == AckResult.OK  # a resend: answered again, no change
    host.until(lambda: len(host.of(ImuSample)) >= 10, 2.0)
    stop = _command(host, MsgType.CMD_STOP, 18)
    assert stop.result == AckResult.OK
    host.pump(0.5)
    assert not [s for s in host.of(ImuSample) if s.seq > stop.seq]  # stop stops the stream
    acks = [(a.acked_seq, a.result) for a in host.of(Ack)]
    assert [s for s, _ in acks] == [10, 11, 12, 13, 14, 15, 17, 17, 18]  # every command answered, in order
    log = dev.log.last["command"]
    assert log["commands"] == 9 and log["commands_dropped"] == 0  # the bad-CRC frame never was a command
    assert dev.log.counters()["streaming"] == 0


def test_host_decodes_what_the_firmware_says_it_sent_with_the_host_encoders_values(board):
    dev, host = board
    start = _command(host, MsgType.CMD_START, 1)
    host.until(lambda: sum(s.flags & STATUS_FLAG_STREAMING for s in host.of(Status)) >= 2, 4.0)
    stop = _command(host, MsgType.CMD_STOP, 2)
    host.pump(0.3)
    samples = host.of(ImuSample)
    assert len(samples) > 60 and all(s.seq > start.seq for s in samples)
    # the status counter: the firmware logs what it queued before each heartbeat it numbers
    statuses = [s for s in host.of(Status) if s.seq > start.seq]
    assert len(statuses) >= 2
    for st in statuses:
        ev = dev.log.wait_for(lambda e, q=st.seq: e["event"] == "status" and e["seq"] == q, 2.0)
        assert ev is not None, st
        assert ev["frames_sent"] == st.seq and ev["tx_dropped"] == st.tx_dropped == 0  # every seq went out
        assert ev["imu_sent"] == sum(s.seq < st.seq for s in samples)  # ... and every IMU frame came in
    seqs = [f.seq for _, f in host.frames]
    assert seqs == list(range(seqs[0], seqs[0] + len(seqs)))  # no frame lost, none torn
    assert dev.log.counters()["imu_sent"] == len(samples) and stop.seq > samples[-1].seq
    # device clock: sample k is due k * 1e6 / 60 us after the first, exactly
    ts = np.array([s.timestamp_us for s in samples], np.int64)
    np.testing.assert_array_equal(ts - ts[0], np.arange(len(ts)) * 1_000_000 // 60)
    # values: exactly what the host encoder sends for the same table rows
    _assert_same_samples(samples, _expected(samples))


def test_set_rate_shows_in_the_timestamps_and_the_table_loops(board):
    dev, host = board
    _command(host, MsgType.CMD_START, 1)
    host.until(lambda: len(host.of(ImuSample)) >= 20, 2.0)
    change = _command(host, MsgType.CMD_SET_RATE, 2, rate_hz=200)
    assert change.result == AckResult.OK
    host.until(lambda: sum(s.seq > change.seq for s in host.of(ImuSample)) >= 300, 4.0)  # > 240 rows: loops
    info = _command(host, MsgType.CMD_GET_INFO, 3)
    _command(host, MsgType.CMD_STOP, 4)
    host.pump(0.2)
    samples = host.of(ImuSample)
    before = [s for s in samples if s.seq < change.seq]
    after = [s for s in samples if s.seq > change.seq]
    assert set(np.diff([s.timestamp_us for s in before]).tolist()) <= {16666, 16667}
    # the first sample at the new rate comes one new period after the last old one, every one after
    # it one period later; a host that stops reading for a while (a loaded machine) makes the device
    # drop whole samples from its full queue (counted, with a seq gap), so a step may be k periods
    steps = np.diff([before[-1].timestamp_us] + [s.timestamp_us for s in after])
    assert (steps > 0).all() and (steps % 5000 == 0).all()
    assert np.mean(steps == 5000) >= 0.9
    t_wall = [t for t, f in host.frames if isinstance(f, ImuSample) and f.seq > change.seq]
    assert (len(t_wall) - 1) / (t_wall[-1] - t_wall[0]) > 150  # paced in real time at about 200 Hz
    new_info = next(f for f in host.of(DeviceInfo) if f.seq == info.seq + 1)
    assert new_info.sample_rate_hz == 200 and new_info.flags & DEVICE_FLAG_STREAMING
    # rows run on across the rate change (no resampling) and wrap after 240
    assert len(samples) > 240
    _assert_same_samples(samples, _expected(samples))


def test_stop_and_start_again_continue_the_table_and_the_seq(board):
    dev, host = board
    _command(host, MsgType.CMD_START, 1)
    host.until(lambda: len(host.of(ImuSample)) >= 30, 2.0)
    stop = _command(host, MsgType.CMD_STOP, 2)
    host.pump(0.6)
    first = [s for s in host.of(ImuSample)]
    assert all(s.seq < stop.seq for s in first)
    again = _command(host, MsgType.CMD_START, 3)
    host.until(lambda: sum(s.seq > again.seq for s in host.of(ImuSample)) >= 30, 2.0)
    second = [s for s in host.of(ImuSample) if s.seq > again.seq]
    # a restart is anchored at the start command: at least the idle time after the last sample
    assert second[0].timestamp_us - first[-1].timestamp_us > 500_000
    _assert_same_samples(first + second, _expected(first + second))  # rows continue where they stopped


def _alive(pid: int) -> bool:
    """The process exists and is not a zombie (a container's init may be slow to reap orphans)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.skipif(shutil.which("pgrep") is None, reason="package missing: procps (pgrep)")
def test_no_emulator_outlives_the_process_that_started_it(qemu_image, tmp_path):
    """SIGKILL the mock-device process (no cleanup can run): its QEMU goes with it."""
    import signal
    import sys
    import time

    link = tmp_path / "tty"
    proc = subprocess.Popen([sys.executable, "-m", "poseaug_stream.stream.mock", "--qemu", "--qemu-image",
                             str(qemu_image), "--link", str(link)], stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stderr.readline()
        assert "firmware on QEMU mps2-an385" in line and str(link) in line, line
        kids = subprocess.run(["pgrep", "-P", str(proc.pid)], capture_output=True, text=True).stdout.split()
        assert len(kids) == 1
        qemu_pid = int(kids[0])
        assert "qemu-system-arm" in open(f"/proc/{qemu_pid}/cmdline").read()
        proc.send_signal(signal.SIGKILL)
        proc.wait(5)
        end = time.monotonic() + 5
        while time.monotonic() < end and _alive(qemu_pid):
            time.sleep(0.05)
        assert not _alive(qemu_pid)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(5)


def test_runs_without_semihosting_as_on_a_board_with_no_debugger(qemu_image):
    """The semihosting BKPT then faults: the HardFault handler skips it and the firmware streams on."""
    import os
    import select
    import time
    import tty

    from poseaug_stream.stream.mock.qemu import qemu_command

    cmd = qemu_command(qemu_image)
    i = cmd.index("-semihosting-config")
    cmd = cmd[:i] + cmd[i + 2:]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        port = re.search(r"char device redirected to (\S+)", proc.stdout.readline()).group(1)
        fd = os.open(port, os.O_RDWR | os.O_NOCTTY)
        tty.setraw(fd)
        time.sleep(1.2)  # a pty nobody held open is polled by QEMU once a second
        os.write(fd, encode_message(Command(seq=1, timestamp_us=0, kind=MsgType.CMD_START)))
        dec, frames = StreamDecoder(), []
        end = time.monotonic() + 1.5
        while time.monotonic() < end:
            if select.select([fd], [], [], 0.05)[0]:
                frames += dec.feed(os.read(fd, 65536))
        os.close(fd)
    finally:
        proc.terminate()
        _, err = proc.communicate(timeout=10)
    acks = [(f.acked_seq, f.result) for f in frames if isinstance(f, Ack)]
    assert acks == [(1, AckResult.OK)] and sum(isinstance(f, ImuSample) for f in frames) > 60
    assert "poseaug-fw:" not in err  # no log without semihosting


def test_an_image_qemu_cannot_boot_is_one_line_and_leaves_nothing_behind(qemu_image, tmp_path):
    from poseaug_stream.errors import InputError

    bad = tmp_path / "big.elf"
    bad.write_bytes(bytes(5_000_000))  # not an ELF, and larger than the board's 4 MB of code memory
    dev = QemuDevice(image=bad, link=str(tmp_path / "tty"))
    with pytest.raises(InputError, match=r"^qemu-system-arm: did not start the board: .*Could not load kernel") as e:
        dev.start()
    assert "\n" not in str(e.value) and not (tmp_path / "tty").exists() and dev.proc.poll() is not None
    with pytest.raises(InputError, match="no such firmware image"):
        QemuDevice(image=tmp_path / "missing.elf").start()


@pytest.mark.skipif(shutil.which("pgrep") is None, reason="package missing: procps (pgrep)")
def test_ctrl_c_stops_the_emulator_and_removes_the_link(qemu_image, tmp_path):
    import signal
    import sys

    link = tmp_path / "tty"
    proc = subprocess.Popen([sys.executable, "-m", "poseaug_stream.cli", "mock-device", "--qemu", "--qemu-image",
                             str(qemu_image), "--link", str(link)], stderr=subprocess.PIPE, text=True)
    try:
        assert "firmware on QEMU" in proc.stderr.readline() and link.is_symlink()
        qemu_pid = int(subprocess.run(["pgrep", "-P", str(proc.pid)], capture_output=True, text=True).stdout.split()[0])
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(5)
    assert proc.returncode == 0 and not link.exists() and not _alive(qemu_pid)
    assert "mock device (QEMU): sent 0 IMU frames" in err  # nobody started it
