"""Before a capture loads its model: is the serial port there, and may we open it?"""

from __future__ import annotations

import errno
import os
import threading
import time
import tty

import pytest

from poseaug_stream.cli import main
from poseaug_stream.errors import InputError
from poseaug_stream.stream.sources import ReconnectPolicy, SerialSource, SerialSourceConfig
from poseaug_stream.stream.sources.serial import probe
from poseaug_stream.stream.sources.serial.probe import check_serial_port

serial = pytest.importorskip("serial", reason="package missing: pyserial")


@pytest.fixture
def pty_path():
    master, slave = os.openpty()
    tty.setraw(slave)
    yield os.ttyname(slave)
    os.close(master)
    os.close(slave)


@pytest.fixture
def no_model_load(monkeypatch):
    import poseaug_stream.stream.inference as inference

    monkeypatch.setattr(inference, "load_estimator", lambda *a, **k: pytest.fail("the model was loaded first"))


def test_missing_port_fails_at_once_with_the_ports_present(tmp_path, monkeypatch):
    monkeypatch.setattr(probe, "present_ports", lambda: ["/dev/ttyUSB0 (CP2102 USB to UART)", "/dev/ttyS0"])
    t0 = time.monotonic()
    with pytest.raises(InputError) as exc:
        check_serial_port(str(tmp_path / "ttyNOPE"), wait_s=0)
    assert time.monotonic() - t0 < 0.1
    assert str(exc.value) == (f"serial:{tmp_path / 'ttyNOPE'}: cannot open: no such port; serial ports present: "
                              "/dev/ttyUSB0 (CP2102 USB to UART), /dev/ttyS0")


def test_a_port_whose_folder_does_not_exist_is_not_waited_for(tmp_path):
    t0 = time.monotonic()
    with pytest.raises(InputError, match="no such port \\(no folder .*nodir\\)"):
        check_serial_port(str(tmp_path / "nodir" / "tty"), wait_s=5.0)
    assert time.monotonic() - t0 < 0.1


def test_a_port_that_appears_during_the_wait_is_taken(tmp_path, pty_path):
    link = tmp_path / "tty"
    said = []
    threading.Timer(0.3, lambda: os.symlink(pty_path, link)).start()
    t0 = time.monotonic()
    check_serial_port(str(link), wait_s=1.5, on_wait=said.append)
    assert 0.25 < time.monotonic() - t0 < 1.0
    assert len(said) == 1 and said[0].startswith(f"waiting up to 1.5 s for {link} to appear (plug the device in; "
                                                 "--wait 0 to fail at once); serial ports present: ")


def test_permission_error_names_the_group_and_does_not_wait(pty_path):
    import grp

    group = grp.getgrgid(os.stat(pty_path).st_gid).gr_name
    t0 = time.monotonic()
    with pytest.raises(InputError) as exc:
        check_serial_port(pty_path, wait_s=5.0, access=lambda p, m: False)
    assert time.monotonic() - t0 < 0.1
    assert str(exc.value) == (f"serial:{pty_path}: cannot open: permission denied: add your user to the '{group}' "
                              f"group that owns it (sudo usermod -aG {group} $USER, then log in again) or install a "
                              "udev rule giving you access")


def test_urls_and_present_ports_pass(pty_path):
    check_serial_port("loop://", wait_s=0)
    check_serial_port(pty_path, wait_s=0)


def test_a_permission_error_at_open_says_what_to_do(monkeypatch, pty_path):
    def refuse(*a, **k):
        raise serial.SerialException(errno.EACCES, f"could not open port {pty_path}: Permission denied")

    monkeypatch.setattr(serial, "serial_for_url", refuse)
    src = SerialSource(SerialSourceConfig(pty_path, reconnect=ReconnectPolicy(connect_timeout_s=0)))
    with pytest.raises(InputError, match=r"cannot open \(.*permission denied: add your user to the '\w+' group"):
        src.open()


def test_stream_waits_for_the_port_before_loading_the_model(tmp_path, capsys, no_model_load):
    t0 = time.monotonic()
    assert main(["stream", "--serial", str(tmp_path / "ttyNOPE"), "--wait", "0.5", "--quiet"]) == 2
    elapsed = time.monotonic() - t0
    err = capsys.readouterr().err.strip().splitlines()
    assert 0.5 <= elapsed < 1.5
    assert len(err) == 2 and err[0].startswith(f"stream: waiting up to 0.5 s for {tmp_path / 'ttyNOPE'} to appear")
    assert err[1].startswith(f"poseaug: error: serial:{tmp_path / 'ttyNOPE'}: cannot open: no such port after 0.5 s; "
                             "serial ports present: ")


def test_stream_with_wait_0_fails_at_once(tmp_path, capsys, no_model_load):
    t0 = time.monotonic()
    assert main(["stream", "--serial", str(tmp_path / "ttyNOPE"), "--wait", "0", "--quiet"]) == 2
    assert time.monotonic() - t0 < 0.5
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot open: no such port; serial ports present:" in err[0]
