"""Before a capture loads its model: is the HID device there (absent / not permitted / present)?"""

from __future__ import annotations

import threading
import time

import pytest

from poseaug_stream.cli import main
from poseaug_stream.errors import InputError
from poseaug_stream.stream.sources.hid import probe
from poseaug_stream.stream.sources.hid.probe import check_hid_device, present_devices
from tests.mocks.hid import FakeHidBus, hid_info

SUIT = hid_info(0x1209, 0x0001, "/dev/hidraw3", "Acme", "IMU suit")
OTHERS = (hid_info(0x046D, 0xC52B, "/dev/hidraw0", "Logitech", "USB Receiver", 0),
          hid_info(0x046D, 0xC52B, "/dev/hidraw1", "Logitech", "USB Receiver", 1),
          hid_info(0x0483, 0x5750, "/dev/hidraw2"))


def test_present_devices_are_listed_once_each():
    assert present_devices(FakeHidBus(*OTHERS).enumerate) == ["046d:c52b Logitech USB Receiver", "0483:5750"]


def test_absent_device_lists_the_devices_present():
    bus = FakeHidBus(*OTHERS)
    t0 = time.monotonic()
    with pytest.raises(InputError) as exc:
        check_hid_device(0x1209, 0x0001, enumerate_fn=bus.enumerate)
    assert time.monotonic() - t0 < 0.1
    assert str(exc.value) == ("hid:1209:0001: cannot open: device absent (no HID device 1209:0001); HID devices "
                              "present: 046d:c52b Logitech USB Receiver, 0483:5750")


def test_present_but_not_permitted_names_the_node_and_the_udev_rule():
    bus = FakeHidBus(SUIT, *OTHERS)
    asked = []

    def access(path, mode):
        asked.append(path)
        return False

    with pytest.raises(InputError) as exc:
        check_hid_device(0x1209, 0x0001, wait_s=5.0, enumerate_fn=bus.enumerate, access=access)
    msg = str(exc.value)
    assert asked == ["/dev/hidraw3"] and bus.calls == 1  # no waiting on a permission error
    assert msg.startswith("hid:1209:0001: cannot open: device present (/dev/hidraw3) but not permitted")
    assert 'ATTRS{idVendor}=="1209", ATTRS{idProduct}=="0001"' in msg and "udevadm" in msg


def test_present_and_permitted_passes():
    check_hid_device(0x1209, 0x0001, enumerate_fn=FakeHidBus(SUIT).enumerate, access=lambda p, m: True)
    # libusb-backend paths ("1-2:1.0") are not device nodes: nothing to check on them
    usb = hid_info(0x1209, 0x0001, "1-2:1.0")
    check_hid_device(0x1209, 0x0001, enumerate_fn=FakeHidBus(usb).enumerate, access=lambda p, m: False)


def test_a_device_plugged_in_during_the_wait_is_found():
    bus = FakeHidBus(*OTHERS)
    said = []
    threading.Timer(0.3, lambda: bus.devices.append(SUIT)).start()
    t0 = time.monotonic()
    check_hid_device(0x1209, 0x0001, wait_s=1.5, on_wait=said.append, enumerate_fn=bus.enumerate,
                     access=lambda p, m: True)
    assert 0.25 < time.monotonic() - t0 < 1.0
    assert said == ["waiting up to 1.5 s for HID device 1209:0001 to appear (plug it in; --wait 0 to fail at once)"]


def test_stream_fails_before_loading_the_model(monkeypatch, capsys):
    import poseaug_stream.stream.inference as inference

    monkeypatch.setattr(probe, "_hidapi_enumerate", FakeHidBus(*OTHERS).enumerate)
    monkeypatch.setattr(inference, "load_estimator", lambda *a, **k: pytest.fail("the model was loaded first"))
    t0 = time.monotonic()
    assert main(["stream", "--hid", "1234:5678", "--wait", "0", "--quiet"]) == 2
    assert time.monotonic() - t0 < 1.0
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["poseaug: error: hid:1234:5678: cannot open: device absent (no HID device 1234:5678); HID devices "
                   "present: 046d:c52b Logitech USB Receiver, 0483:5750"]
