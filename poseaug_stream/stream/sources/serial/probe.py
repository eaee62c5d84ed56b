"""Is a serial port there, and may we open it? Answered before a capture loads its model.

``poseaug stream --serial /dev/ttyNOPE`` used to load the pose model (seconds, hundreds of MB)
and only then fail to open the port. :func:`check_serial_port` looks at the path without
opening it (opening a USB-serial adapter toggles DTR, which resets many boards), so it costs
microseconds, and says what to do: the ports that are present, or the group that owns the
device when the error is a permission one.

A path that does not exist yet but whose folder does (``/dev/ttyUSB0`` before the adapter is
plugged in; udev creates it within a second of the plug) is waited for up to ``wait_s``, with
a line saying so: a capture is often started first and the device plugged in second. A path
whose folder does not exist cannot appear and fails at once, as do permission errors (waiting
does not grant them). pyserial URLs (``loop://``, ``socket://``, ``spy://``) are left to the
open itself.
"""

from __future__ import annotations

import grp
import os
import time
from pathlib import Path
from typing import Callable

from poseaug_stream.errors import InputError

_POLL_S = 0.05


def present_ports() -> list[str]:
    """The serial ports pyserial finds (``/dev/ttyUSB0 (CP2102 USB to UART)``, ...)."""
    try:
        from serial.tools import list_ports

        return [f"{p.device} ({p.description})" if p.description and p.description != "n/a" else p.device
                for p in sorted(list_ports.comports(), key=lambda p: p.device)]
    except (ImportError, OSError):
        return []


def _ports_hint() -> str:
    ports = present_ports()
    return "serial ports present: " + (", ".join(ports) if ports else "none found")


def permission_hint(path: str | Path) -> str:
    """What to do about a device node we may not open (its group, the usual fix)."""
    try:
        st = os.stat(path)
        group = grp.getgrgid(st.st_gid).gr_name
    except (OSError, KeyError):
        group = "dialout"
    return (f"permission denied: add your user to the '{group}' group that owns it "
            f"(sudo usermod -aG {group} $USER, then log in again) or install a udev rule giving you access")


def check_serial_port(port: str, wait_s: float = 0.0, on_wait: Callable[[str], None] | None = None,
                      access: Callable[[str, int], bool] = os.access) -> None:
    """Raise :class:`InputError` (one line, with what to do) when ``port`` cannot be opened.

    ``on_wait(message)`` is told once when the port is waited for; ``access`` is ``os.access``
    (injectable: root passes every permission check)."""
    if "://" in port:
        return
    name = f"serial:{port}"
    path = Path(port)
    if not path.exists():
        if not path.parent.is_dir():
            raise InputError(name, None, f"cannot open: no such port (no folder {path.parent}); {_ports_hint()}")
        if wait_s > 0:
            if on_wait is not None:
                on_wait(f"waiting up to {wait_s:g} s for {port} to appear (plug the device in; --wait 0 to fail at "
                        f"once); {_ports_hint()}")
            deadline = time.monotonic() + wait_s
            while not path.exists() and time.monotonic() < deadline:
                time.sleep(_POLL_S)
        if not path.exists():
            waited = f" after {wait_s:g} s" if wait_s > 0 else ""
            raise InputError(name, None, f"cannot open: no such port{waited}; {_ports_hint()}")
    if not access(str(path), os.R_OK | os.W_OK):
        raise InputError(name, None, f"cannot open: {permission_hint(path)}")
