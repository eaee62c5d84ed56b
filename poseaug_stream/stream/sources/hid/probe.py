"""Is a HID device there, and may we open it? Answered before a capture loads its model.

hidapi's ``open()`` says "open failed" both when the device is absent and when its node
(``/dev/hidraw*``) is not ours to open, and the capture used to find out only after loading
the model. :func:`check_hid_device` asks hidapi's enumeration instead (no open, microseconds),
tells the two cases apart and says what to do: the HID devices present, or the udev rule that
grants access. A device that is absent is waited for up to ``wait_s`` (plugged in after the
command started), with a line saying so; a permission error fails at once.
"""

from __future__ import annotations

import os
import time
from typing import Callable

from poseaug_stream.errors import InputError

_POLL_S = 0.1


def _hidapi_enumerate(vendor_id: int = 0, product_id: int = 0) -> list[dict]:
    try:
        import hid
    except ImportError:
        raise InputError(None, "hid", "the hidapi package is not installed (pip install hidapi)") from None
    return list(hid.enumerate(vendor_id, product_id))


def describe(info: dict) -> str:
    """``1209:0001 Acme IMU suit`` from one hidapi enumeration entry."""
    name = " ".join(str(info.get(k) or "").strip() for k in ("manufacturer_string", "product_string")).strip()
    ids = f"{int(info.get('vendor_id', 0)):04x}:{int(info.get('product_id', 0)):04x}"
    return f"{ids} {name}" if name else ids


def present_devices(enumerate_fn: Callable[..., list[dict]] | None = None) -> list[str]:
    """The HID devices present, one string each, without duplicates (one per interface)."""
    return sorted({describe(d) for d in (enumerate_fn or _hidapi_enumerate)(0, 0)})


def _path(info: dict) -> str:
    p = info.get("path", b"")
    return p.decode("utf-8", "replace") if isinstance(p, bytes) else str(p)


def udev_rule(vendor_id: int, product_id: int) -> str:
    return (f'SUBSYSTEM=="hidraw", ATTRS{{idVendor}}=="{vendor_id:04x}", ATTRS{{idProduct}}=="{product_id:04x}", '
            'MODE="0660", TAG+="uaccess"')


def check_hid_device(vendor_id: int, product_id: int, wait_s: float = 0.0,
                     on_wait: Callable[[str], None] | None = None,
                     enumerate_fn: Callable[..., list[dict]] | None = None,
                     access: Callable[[str, int], bool] = os.access) -> None:
    """Raise :class:`InputError` (one line, with what to do) when the device cannot be opened.

    ``enumerate_fn(vid, pid)`` is ``hid.enumerate`` (injectable, tests); ``access`` is
    ``os.access``, asked about the device's node when hidapi names one (``/dev/hidraw3``)."""
    enumerate_fn = enumerate_fn or _hidapi_enumerate
    ids = f"{vendor_id:04x}:{product_id:04x}"
    name = f"hid:{ids}"
    found = enumerate_fn(vendor_id, product_id)
    if not found and wait_s > 0:
        if on_wait is not None:
            on_wait(f"waiting up to {wait_s:g} s for HID device {ids} to appear (plug it in; --wait 0 to fail at "
                    "once)")
        deadline = time.monotonic() + wait_s
        while not found and time.monotonic() < deadline:
            time.sleep(_POLL_S)
            found = enumerate_fn(vendor_id, product_id)
    if not found:
        others = present_devices(enumerate_fn)
        waited = f" after {wait_s:g} s" if wait_s > 0 else ""
        raise InputError(name, None, f"cannot open: device absent (no HID device {ids}{waited}); HID devices "
                                     f"present: {', '.join(others) if others else 'none'}")
    nodes = [_path(d) for d in found if _path(d).startswith("/dev/")]
    if nodes and not any(access(n, os.R_OK | os.W_OK) for n in nodes):
        rule = udev_rule(vendor_id, product_id)
        raise InputError(name, None, f"cannot open: device present ({nodes[0]}) but not permitted; add the udev rule "
                                     f"{rule} to /etc/udev/rules.d/70-poseaug.rules, then 'sudo udevadm control "
                                     "--reload && sudo udevadm trigger' and replug it")
