"""The device library on an emulated Cortex-M3: QEMU's ``mps2-an385`` board running the
bare-metal firmware of ``firmware_protocol/qemu`` with its UART on a pseudo-terminal.

:class:`QemuDevice` boots the image (building it first when it is missing, :func:`build_image`),
reads the pty path QEMU prints, waits for the firmware's boot line, holds the pty's slave side
open (so QEMU treats the UART as wired from the start, as a board on a USB-serial adapter is),
checks that QEMU reads it, and
links it at ``link`` like the mock device does: ``poseaug stream --serial LINK`` opens it as it
would open ``/dev/ttyUSB0``. The firmware logs every event over semihosting (QEMU's stderr);
:class:`FirmwareLog` keeps them, so tests compare what the firmware says it sent with what the
host decoded. QEMU dies with the thread that started it (``PR_SET_PDEATHSIG``), so a killed
parent leaves no emulator behind.

Time: the firmware's clock is a free-running hardware timer, which QEMU drives from the host
clock, so the stream is paced in real time as hardware's is (measured: device/host clock ratio
1.0001). ``icount_shift`` (QEMU ``-icount shift=N``) ties emulated time to the instruction
count instead: deterministic instruction for instruction, but the emulated clock then falls
behind real time (by 8-12 % at shift 5 on this machine: virtual time advances by the instruction
count while the core runs, by real time only while it sleeps), so it is off by default. Frame
timestamps are exact either way: sample ``k`` after a start is stamped ``t0 + floor(k * 1e6 / rate)``.
"""

from __future__ import annotations

import contextlib
import ctypes
import fcntl
import logging
import os
import queue
import re
import shutil
import signal
import struct
import subprocess
import sys
import termios
import threading
import time
import tty
from collections import deque
from pathlib import Path
from typing import Callable

from poseaug_stream.errors import InputError
from poseaug_stream.stream.mock.ptylink import publish_link, stop_process

log = logging.getLogger(__name__)

QEMU = "qemu-system-arm"
MACHINE = "mps2-an385"
REPO_ROOT = Path(__file__).resolve().parents[3]
SOURCE_DIR = REPO_ROOT / "firmware_protocol" / "qemu"
#: Where ``make test-firmware`` (the qemu_device target of firmware_protocol/c) builds the image.
DEFAULT_BUILD_DIR = REPO_ROOT / "firmware_protocol" / "c" / "build" / "qemu"
IMAGE_NAME = "poseaug_qemu_device.elf"
#: Off (None): real-time pacing (see the module docstring). 5 = 2^5 ns per instruction, the
#: board's 25 MHz-class speed, when deterministic emulated time matters more than pacing.
ICOUNT_SHIFT = None
LOG_PREFIX = "poseaug-fw: "
_PTY_LINE = re.compile(r"char device redirected to (\S+) \(label serial0\)")
_INSTALL_QEMU = ("install the Debian package qemu-system-arm (as root: apt-get install -y --no-install-recommends "
                 "qemu-system-arm; make test-firmware does it)")


def find_image(build_dir: str | Path = DEFAULT_BUILD_DIR) -> Path | None:
    """The built firmware image, or None."""
    p = Path(build_dir) / IMAGE_NAME
    return p if p.is_file() else None


def build_image(build_dir: str | Path = DEFAULT_BUILD_DIR, python: str = sys.executable,
                timeout_s: float = 600.0) -> Path:
    """Configure and build the image with cmake (the motion table is made with ``python``);
    raises :class:`InputError` (one line) when a tool is missing or the build fails."""
    build_dir = Path(build_dir)
    for tool, what in (("cmake", "cmake (apt-get install -y cmake)"),
                       ("arm-none-eabi-gcc", "the Debian package gcc-arm-none-eabi (apt-get install -y "
                                             "gcc-arm-none-eabi; make test-firmware does it)")):
        if shutil.which(tool) is None:
            raise InputError("qemu firmware", None, f"cannot build the image: {tool} is missing: install {what}")
    steps = [["cmake", "-S", str(SOURCE_DIR), "-B", str(build_dir),
              f"-DCMAKE_TOOLCHAIN_FILE={SOURCE_DIR / 'arm-none-eabi.cmake'}", f"-DPOSEAUG_PYTHON={python}"],
             ["cmake", "--build", str(build_dir)]]
    for step in steps:
        r = subprocess.run(step, capture_output=True, text=True, timeout=timeout_s)
        if r.returncode != 0:
            last = (r.stderr.strip() or r.stdout.strip()).splitlines()[-1:] or ["no output"]
            raise InputError("qemu firmware", None, f"'{' '.join(step[:2])}' failed: {last[0]} (build dir {build_dir})")
    image = find_image(build_dir)
    if image is None:
        raise InputError("qemu firmware", None, f"the build made no {IMAGE_NAME} in {build_dir}")
    return image


def qemu_command(image: str | Path, drop_commands: int = 0, icount_shift: int | None = ICOUNT_SHIFT,
                 qemu: str = QEMU) -> list[str]:
    """The emulator's command line: no display, no monitor, no network, UART0 on a new pty,
    semihosting for the firmware's options and log."""
    if drop_commands < 0:
        raise InputError(None, "drop_commands", f"must be >= 0, got {drop_commands}")
    args = ["poseaug-fw"] + ([f"drop-commands={int(drop_commands)}"] if drop_commands else [])
    cmd = [qemu, "-M", MACHINE, "-nodefaults", "-nic", "none", "-display", "none", "-monitor", "none",
           "-serial", "pty", "-kernel", str(image),
           "-semihosting-config", "enable=on,target=native," + ",".join(f"arg={a}" for a in args)]
    if icount_shift is not None:
        cmd += ["-icount", f"shift={int(icount_shift)}"]
    return cmd


def _pdeathsig_setter() -> Callable[[], None]:
    """A function for the child (before exec) that asks for SIGKILL when the parent thread dies
    (Linux prctl). prctl is looked up here, in the parent: the child only calls it."""
    try:
        prctl = ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):  # not Linux: no tie; stop() still ends QEMU
        return lambda: None
    pr_set_pdeathsig = 1
    return lambda: prctl(pr_set_pdeathsig, int(signal.SIGKILL))


def parse_log_line(text: str) -> dict | None:
    """``"poseaug-fw: event=status t_us=5 seq=3 ..."`` -> ``{"event": "status", "t_us": 5, ...}``."""
    if not text.startswith(LOG_PREFIX):
        return None
    out: dict = {}
    for item in text[len(LOG_PREFIX):].split():
        key, sep, value = item.partition("=")
        if not sep:
            out.setdefault("words", []).append(item)
            continue
        out[key] = int(value) if value.isdigit() else value
    return out if "event" in out else None


class FirmwareLog:
    """The firmware's semihosting events (a bounded history) and the newest of each kind."""

    def __init__(self, keep: int = 100_000):
        self.events: deque[dict] = deque(maxlen=keep)
        self.last: dict[str, dict] = {}
        self.other_lines: deque[str] = deque(maxlen=50)  # QEMU's own messages
        self._cond = threading.Condition()

    def add_line(self, text: str) -> None:
        ev = parse_log_line(text.strip())
        with self._cond:
            if ev is None:
                if text.strip():
                    self.other_lines.append(text.strip())
            else:
                self.events.append(ev)
                self.last[ev["event"]] = ev
            self._cond.notify_all()

    def wait_for(self, match: Callable[[dict], bool], timeout_s: float) -> dict | None:
        """The first event (from the whole history) for which ``match`` is true, waiting up to ``timeout_s``."""
        end = time.monotonic() + timeout_s
        with self._cond:
            seen = 0
            while True:
                events = list(self.events)
                for ev in events[seen:]:
                    if match(ev):
                        return ev
                seen = len(events)
                left = end - time.monotonic()
                if left <= 0:
                    return None
                self._cond.wait(left)

    def counters(self) -> dict:
        """The firmware's counters as of its newest event."""
        with self._cond:
            latest = self.events[-1] if self.events else {}
        keys = ("frames_sent", "imu_sent", "tx_dropped", "commands", "commands_dropped", "streaming", "rate_hz")
        return {k: latest[k] for k in keys if k in latest}


class QemuDevice:
    """The emulated wearable on a pty (see the module docstring).

    >>> with QemuDevice(link="/tmp/poseaug-tty") as dev:   # boots idle
    ...     ...                                            # poseaug stream --serial /tmp/poseaug-tty
    ...     dev.log.counters()["imu_sent"]
    """

    def __init__(self, image: str | Path | None = None, link: str | Path | None = None, drop_commands: int = 0,
                 icount_shift: int | None = ICOUNT_SHIFT, build_dir: str | Path = DEFAULT_BUILD_DIR,
                 qemu: str = QEMU, boot_timeout_s: float = 10.0):
        self.image = None if image is None else Path(image)
        self.link = None if link is None else str(link)
        self.drop_commands = int(drop_commands)
        self.icount_shift = icount_shift
        self.build_dir = Path(build_dir)
        self.qemu = qemu
        self.boot_timeout_s = boot_timeout_s
        self.proc: subprocess.Popen | None = None
        self.port: str | None = None
        self.log = FirmwareLog()
        self._slave: int | None = None
        self._threads: list[threading.Thread] = []

    def start(self) -> str:
        """Build the image if needed, boot it, wire and link the pty; returns the path to open."""
        if shutil.which(self.qemu) is None:
            raise InputError(self.qemu, None, f"not installed: {_INSTALL_QEMU}")
        if self.image is None:
            self.image = find_image(self.build_dir) or build_image(self.build_dir)
        elif not self.image.is_file():
            raise InputError(self.image, None, "no such firmware image")
        cmd = qemu_command(self.image, self.drop_commands, self.icount_shift, self.qemu)
        log.debug("starting %s", " ".join(cmd))
        self.proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                     text=True, bufsize=1, preexec_fn=_pdeathsig_setter())
        try:
            self._reader(self.proc.stderr, self.log.add_line, "qemu-stderr")
            self.port = self._read_pty_path()
            self._wait_for_boot()
            self._wire_uart()
            if self.link:
                publish_link(self.link, self.port)
        except BaseException:
            self.stop()
            raise
        return self.link or self.port

    def _read_pty_path(self) -> str:
        """QEMU prints the pty's path on stdout as it starts (EOF there: it died)."""
        found: queue.Queue = queue.Queue()

        def on_line(line: str) -> None:
            m = _PTY_LINE.search(line)
            if m:
                found.put(m.group(1))
            self.log.add_line(line)

        self._reader(self.proc.stdout, on_line, "qemu-stdout", at_end=lambda: found.put(None))
        try:
            port = found.get(timeout=self.boot_timeout_s)
        except queue.Empty:
            raise self._boot_error(f"no pty within {self.boot_timeout_s:g} s") from None
        if port is None:  # stdout ended: QEMU exited
            raise self._boot_error("it exited without a pty")
        return port

    def _wait_for_boot(self) -> None:
        """The firmware's first log line says it runs (QEMU prints the pty before it loads the image)."""
        end = time.monotonic() + self.boot_timeout_s
        while self.proc.poll() is None and time.monotonic() < end:
            if self.log.wait_for(lambda ev: ev["event"] == "boot", 0.05) is not None:
                return
        raise self._boot_error(f"the firmware did not log its boot within {self.boot_timeout_s:g} s")

    def _boot_error(self, fallback: str) -> InputError:
        """QEMU exited (its last message says why) or stalled (``fallback``) while booting."""
        with contextlib.suppress(subprocess.TimeoutExpired):
            self.proc.wait(2)
        exited = self.proc.poll() is not None
        if exited:
            for t in self._threads:
                t.join(2)  # the pipes are at their end: the readers finish
        lines = list(self.log.other_lines)
        why = lines[-1] if exited and lines else fallback
        return InputError(self.qemu, None, f"did not start the board: {why}")

    def _reader(self, stream, sink: Callable[[str], None], name: str, at_end: Callable[[], None] | None = None) -> None:
        def run():
            for line in stream:
                sink(line)
            if at_end is not None:
                at_end()

        t = threading.Thread(target=run, name=name, daemon=True)
        t.start()
        self._threads.append(t)

    def _wire_uart(self) -> None:
        """Hold the slave open and wait until QEMU reads the UART: it polls a pty nobody has
        open only once a second, and would drop commands sent before it noticed."""
        try:
            fd = os.open(self.port, os.O_RDWR | os.O_NOCTTY)
            tty.setraw(fd)
        except (OSError, termios.error):
            raise self._boot_error(f"cannot open its pty {self.port}") from None
        self._slave = fd
        os.write(fd, b"\x00")  # an empty frame: a delimiter the firmware ignores
        end = time.monotonic() + 3.0
        while time.monotonic() < end and self.proc.poll() is None:
            pending = struct.unpack("i", fcntl.ioctl(fd, termios.TIOCOUTQ, b"\0\0\0\0"))[0]
            if pending == 0:
                termios.tcflush(fd, termios.TCIFLUSH)  # what the firmware sent before: nobody heard it
                return
            time.sleep(0.01)
        raise self._boot_error("the emulated UART does not read its input (QEMU stalled)")

    @property
    def running(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def wait(self, timeout: float | None = None) -> int:
        return self.proc.wait(timeout)

    def stop(self) -> None:
        """Stop QEMU (SIGTERM, then SIGKILL), close the pty, remove the link."""
        stop_process(self.proc)
        for t in self._threads:
            t.join(2)
        if self._slave is not None:
            with contextlib.suppress(OSError):
                os.close(self._slave)
            self._slave = None
        if self.link and os.path.islink(self.link) and os.readlink(self.link) == self.port:
            os.unlink(self.link)

    def __enter__(self) -> "QemuDevice":
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop()
