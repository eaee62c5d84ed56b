"""The QEMU runner's parts that need no emulator: the firmware log, the command line, the motion
table's C form, and the CLI's refusals (the emulated board itself: tests/firmware/test_qemu_device.py)."""

from __future__ import annotations

import re
import threading
import time

import numpy as np
import pytest

from poseaug_stream.cli import main
from poseaug_stream.errors import InputError
from poseaug_stream.stream.mock import qemu
from poseaug_stream.stream.mock.firmware_table import expected_rows, motion_table_c, motion_table_recording
from poseaug_stream.stream.mock.qemu import FirmwareLog, QemuDevice, parse_log_line, qemu_command
from poseaug_stream.stream.protocol.recording import DeviceRecording


def test_log_lines_become_events():
    ev = parse_log_line("poseaug-fw: event=status t_us=1000270 seq=3 imu_sent=0 rate_hz=60\n".strip())
    assert ev == {"event": "status", "t_us": 1000270, "seq": 3, "imu_sent": 0, "rate_hz": 60}
    assert parse_log_line("poseaug-fw: event=bad_option ignored") == {"event": "bad_option", "words": ["ignored"]}
    assert parse_log_line("qemu-system-arm: warning: something") is None
    assert parse_log_line("poseaug-fw: no event here") is None


def test_firmware_log_waits_for_an_event_and_keeps_the_newest_counters():
    log = FirmwareLog()
    log.add_line("qemu-system-arm: terminating on signal 15\n")
    log.add_line("poseaug-fw: event=boot t_us=200 frames_sent=0 imu_sent=0\n")
    later = threading.Timer(0.1, log.add_line, ["poseaug-fw: event=status t_us=1000200 seq=5 frames_sent=5 imu_sent=2\n"])
    later.start()
    t0 = time.monotonic()
    ev = log.wait_for(lambda e: e["event"] == "status", 2.0)
    assert ev is not None and ev["seq"] == 5 and time.monotonic() - t0 < 1.5
    assert log.wait_for(lambda e: e["event"] == "boot", 0.0)["t_us"] == 200  # the history is searched too
    assert log.wait_for(lambda e: e["event"] == "never", 0.05) is None
    assert log.counters() == {"frames_sent": 5, "imu_sent": 2}
    assert list(log.other_lines) == ["qemu-system-arm: terminating on signal 15"]


def test_command_line_wires_the_uart_to_a_pty_and_passes_the_fault_knob():
    cmd = qemu_command("fw.elf")
    assert cmd[:3] == ["qemu-system-arm", "-M", "mps2-an385"]
    assert cmd[cmd.index("-serial") + 1] == "pty" and cmd[cmd.index("-kernel") + 1] == "fw.elf"
    assert cmd[cmd.index("-monitor") + 1] == "none" and "-icount" not in cmd  # real-time pacing by default
    assert cmd[cmd.index("-semihosting-config") + 1] == "enable=on,target=native,arg=poseaug-fw"  # an honest device
    cmd = qemu_command("fw.elf", drop_commands=3, icount_shift=5)
    assert cmd[cmd.index("-semihosting-config") + 1].endswith(",arg=poseaug-fw,arg=drop-commands=3")
    assert cmd[cmd.index("-icount") + 1] == "shift=5"
    with pytest.raises(InputError, match="drop_commands"):
        qemu_command("fw.elf", drop_commands=-1)


def test_missing_emulator_or_cross_compiler_is_one_line_naming_the_package(monkeypatch, tmp_path):
    with pytest.raises(InputError) as e:
        QemuDevice(qemu=str(tmp_path / "no-qemu-here")).start()
    assert "install the Debian package qemu-system-arm" in str(e.value) and "\n" not in str(e.value)
    real_which = qemu.shutil.which
    monkeypatch.setattr(qemu.shutil, "which", lambda t: None if t == "arm-none-eabi-gcc" else real_which(t))
    with pytest.raises(InputError, match="arm-none-eabi-gcc is missing: install the Debian package gcc-arm-none-eabi"):
        qemu.build_image(tmp_path / "build")
    assert not (tmp_path / "build").exists()


def _small_recording() -> DeviceRecording:
    rng = np.random.default_rng(3)
    t, n = 3, 2
    return DeviceRecording(50.0, np.array([4, 5]), np.arange(t) * 20_000, np.full((t, n), 0x31, np.uint8),
                           rng.integers(-16384, 16384, (t, n, 4)), rng.integers(-3000, 3000, (t, n, 3)),
                           rng.integers(-900, 900, (t, n, 3)))


def test_motion_table_c_holds_exactly_the_recordings_integers():
    rec = _small_recording()
    text = motion_table_c(rec, origin="test")
    assert "GENERATED" in text and "(test)" in text
    assert "const uint16_t motion_rate_hz = 50;" in text and "const uint32_t motion_samples = 3;" in text
    assert "const uint8_t motion_site_ids[] = {4, 5};" in text and "const uint8_t motion_sensor_count = 2;" in text
    rows = re.findall(r"\{(\d+), \{([-\d, ]+)\}, \{([-\d, ]+)\}, \{([-\d, ]+)\}\},", text)
    assert len(rows) == 3 * 2
    ints = lambda s: [int(v) for v in s.split(", ")]  # noqa: E731
    np.testing.assert_array_equal([int(r[0]) for r in rows], rec.status.ravel())
    np.testing.assert_array_equal([ints(r[1]) for r in rows], rec.quat_q14.reshape(-1, 4))
    np.testing.assert_array_equal([ints(r[2]) for r in rows], rec.acc_raw.reshape(-1, 3))
    np.testing.assert_array_equal([ints(r[3]) for r in rows], rec.gyro_raw.reshape(-1, 3))
    with pytest.raises(ValueError, match="whole-hertz"):
        motion_table_c(DeviceRecording(59.94, rec.site_ids, rec.timestamps_us, rec.status, rec.quat_q14, rec.acc_raw,
                                       rec.gyro_raw))
    with pytest.raises(ValueError, match="gyro"):
        motion_table_c(DeviceRecording(50.0, rec.site_ids, rec.timestamps_us, rec.status, rec.quat_q14, rec.acc_raw))


def test_the_firmware_table_is_a_deterministic_walk_of_six_sensors():
    a, b = motion_table_recording(), motion_table_recording()
    assert a.num_samples == 240 and a.rate_hz == 60 and list(a.site_ids) == [0, 1, 2, 3, 4, 5]
    np.testing.assert_array_equal(a.quat_q14, b.quat_q14)  # the build and the tests agree on every value
    norms = np.linalg.norm(a.quat_q14 / 16384.0, axis=-1)
    assert np.all(np.abs(norms - 1) < 1e-3)  # unit quaternions in Q14
    # sensor-frame specific force of a walking body: about 1 g on average, never clipped
    mean_g = np.linalg.norm(a.acc_raw / 200.0, axis=-1).mean() / 9.81
    assert 0.8 < mean_g < 1.3 and np.all(a.status == 1)
    assert list(expected_rows(a, 238, 4)) == [238, 239, 0, 1]


@pytest.mark.parametrize("extra, message", [
    (["--rate", "100"], "--rate is not for --qemu"),
    (["--replay", "x.npz"], "--replay is not for --qemu"),
    (["--writer", "c"], "--writer is not for --qemu"),
    (["--boot-idle"], "--boot-idle is not for --qemu"),
])
def test_qemu_refuses_the_replay_options(extra, message, capsys):
    assert main(["mock-device", "--qemu", *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("poseaug: error:") and message in err and "\n" not in err


def test_mock_device_needs_a_replay_or_qemu(capsys):
    assert main(["mock-device"]) == 2
    assert "pass --replay FILE (or --qemu for the emulated firmware)" in capsys.readouterr().err
    assert main(["mock-device", "--replay", "x.npz", "--icount", "5"]) == 2
    assert "--qemu-image and --icount go with --qemu" in capsys.readouterr().err
