"""The C ``virtual_device`` (firmware_protocol/tools) as a second, independent writer on a pty.

It plays a ``.pimu`` recording through the C device library. Here we create the pty ourselves,
link its slave like :class:`~.device.MockDevice` does, and hand the master descriptor to the C
program (``--fd N``). With ``commands=True`` it starts idle and streams after ``cmd_start``,
which the serial source sends on connecting, so nothing it writes is flushed by the host's open.
"""

from __future__ import annotations

import os
import subprocess
import tty
from pathlib import Path

from poseaug_stream.errors import InputError
from poseaug_stream.stream.mock.ptylink import publish_link, stop_process

REPO_ROOT = Path(__file__).resolve().parents[3]
#: Where ``make test-firmware`` (cmake) or the tests' direct compile put the binary.
BUILD_DIRS = (REPO_ROOT / "firmware_protocol" / "c" / "build", REPO_ROOT / "firmware_protocol" / "c" / "build-cc")


def find_virtual_device() -> Path | None:
    """The built ``virtual_device`` binary, or None (build it with ``make test-firmware``)."""
    for d in BUILD_DIRS:
        p = d / "virtual_device"
        if p.is_file() and os.access(p, os.X_OK):
            return p
    return None


class VirtualDeviceProcess:
    """``virtual_device --fd <pty master> [--commands] [--speed X] [--loops N] RECORDING``."""

    def __init__(self, recording: str | Path, link: str | Path | None = None, binary: str | Path | None = None,
                 speed: float = 1.0, loops: int = 1, commands: bool = True, status_every: int = 0,
                 start_seq: int = 0):
        binary = Path(binary) if binary else find_virtual_device()
        if binary is None or not Path(binary).is_file():
            raise InputError(binary or "virtual_device", None,
                             "C virtual_device not built: run 'make test-firmware' or pass its path")
        self.binary = Path(binary)
        self.recording = Path(recording)
        self.link = None if link is None else str(link)
        self.args = ["--speed", f"{speed:g}", "--loops", str(loops), "--start-seq", str(start_seq)]
        if commands:
            self.args.append("--commands")
        if status_every:
            self.args += ["--status-every", str(status_every)]
        self.proc: subprocess.Popen | None = None
        self.port: str | None = None
        self._master: int | None = None
        self._slave: int | None = None

    def start(self) -> str:
        """Create the pty (and link) and start the program; returns the path to open."""
        master, slave = os.openpty()
        tty.setraw(slave)
        self._master, self._slave = master, slave  # keep the slave open: the C program writes at once
        self.port = os.ttyname(slave)
        if self.link:
            publish_link(self.link, self.port)
        self.proc = subprocess.Popen([str(self.binary), "--fd", str(master), *self.args, str(self.recording)],
                                     pass_fds=(master,), stderr=subprocess.PIPE)
        return self.link or self.port

    def wait(self, timeout: float | None = None) -> int:
        return self.proc.wait(timeout)

    def stop(self) -> None:
        stop_process(self.proc)
        for fd in (self._master, self._slave):
            if fd is not None:
                try:
                    os.close(fd)
                except OSError:
                    pass
        self._master = self._slave = None
        if self.link and os.path.islink(self.link):
            os.unlink(self.link)

    def __enter__(self) -> "VirtualDeviceProcess":
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop()
