"""Starting the rerun viewer for ``--view``: found, checked and bound to loopback before use.

rerun-sdk's own ``spawn()`` looks for ``rerun`` on PATH only, lets the viewer listen on every
interface (``0.0.0.0:9876``, its default ``--bind``), returns before knowing whether the viewer
came up, and reports a viewer that could not open a window (no display) eight seconds later as
a gRPC ``RuntimeError`` from ``flush()``. Here the viewer is started as a program of our own:

- found on PATH or next to the running interpreter (a venv's ``bin/`` need not be on PATH);
- in ``native`` mode only when there is a display to show its window on;
- with ``--bind`` (127.0.0.1 unless the user opens it) and ``--port``;
- and waited for: it must accept a connection within ``timeout_s``, and a viewer that exits at
  start is reported with its own last message, as one :class:`ViewerError` line.

``web`` mode runs ``rerun --serve-web`` (gRPC server + web viewer over HTTP, no window), for
machines without a display; it is stopped when the sink closes. A native viewer is detached:
its window stays open after the capture, for the user to close.
"""

from __future__ import annotations

import ipaddress
import logging
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from poseaug_stream.errors import PoseaugError

log = logging.getLogger(__name__)

MODES = ("native", "web")
DEFAULT_PORT = 9876  # rerun's own default gRPC port
DEFAULT_WEB_PORT = 9090  # rerun's own default web-viewer port
# A cold viewer start (shader compilation, first window) takes 1-3 s on a slow machine.
START_TIMEOUT_S = 10.0
# After a native viewer listens, how long it must stay up to count as started (see start_viewer).
NATIVE_GRACE_S = 0.5


class ViewerError(PoseaugError):
    """The viewer cannot be shown (missing, no display, failed at start)."""


def find_viewer(environ: dict | None = None) -> str | None:
    """The ``rerun`` executable on PATH, else next to ``sys.executable`` (an unactivated venv)."""
    env = os.environ if environ is None else environ
    found = shutil.which("rerun", path=env.get("PATH", os.defpath))
    if found:
        return found
    beside = Path(sys.executable).parent / ("rerun.exe" if os.name == "nt" else "rerun")
    return str(beside) if beside.is_file() and os.access(beside, os.X_OK) else None


def has_display(environ: dict | None = None) -> bool:
    """Whether a window can be opened: always on Windows/macOS; on Linux/BSD an X11 or Wayland
    display must be named (what the viewer's windowing library, winit, requires)."""
    if sys.platform in ("win32", "darwin"):
        return True
    env = os.environ if environ is None else environ
    return any(env.get(k) for k in ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET"))


def no_display_message(port: int) -> str:
    return ("--view: no display (DISPLAY and WAYLAND_DISPLAY are not set), so no viewer window can be shown "
            "here; record the view for later with --rrd FILE (then 'rerun FILE' on a machine with a screen), or "
            f"serve it with --view web (bound to 127.0.0.1: from your machine, 'ssh -L {DEFAULT_WEB_PORT}:localhost:"
            f"{DEFAULT_WEB_PORT} -L {port}:localhost:{port} HOST' and open http://localhost:{DEFAULT_WEB_PORT})")


def is_loopback(bind: str) -> bool:
    """True when a server bound to ``bind`` is reachable from this machine only."""
    try:
        return ipaddress.ip_address(bind).is_loopback
    except ValueError:
        return bind == "localhost"


def _connect_host(bind: str) -> str:
    """Where to reach a server bound to ``bind`` from this machine."""
    if bind in ("", "0.0.0.0"):
        return "127.0.0.1"
    if bind == "::":
        return "::1"
    return bind


def _accepts(host: str, port: int) -> bool:
    try:
        with socket.create_connection((host, port), timeout=0.2):
            return True
    except OSError:
        return False


def _last_line(fh) -> str:
    fh.seek(0)
    lines = [ln.strip() for ln in fh.read().decode("utf-8", "replace").splitlines() if ln.strip()]
    errors = [ln for ln in lines if "error" in ln.lower()]
    return (errors or lines or ["(no output)"])[-1][:300]


@dataclass
class ViewerProcess:
    """A started (or already running) viewer: ``url`` is what the SDK connects to."""

    url: str
    port: int
    bind: str
    proc: subprocess.Popen | None = None
    web_url: str | None = None
    stop_at_close: bool = False

    def close(self) -> None:
        if self.proc is not None and self.stop_at_close:
            _stop_group(self.proc)


def _stop_group(proc: subprocess.Popen) -> None:
    """Stop the viewer and its children: the ``rerun`` on PATH may be rerun-sdk's Python wrapper,
    which runs the real binary as a child that would outlive a plain terminate()."""
    for sig, wait_s in ((signal.SIGTERM, 5.0), (signal.SIGKILL, 5.0)):
        try:
            os.killpg(proc.pid, sig)
        except (ProcessLookupError, PermissionError):
            pass
        try:
            proc.wait(wait_s)
            # the wrapper may exit first: give the group a moment, then make sure nothing is left
            deadline = time.monotonic() + wait_s
            while _group_alive(proc.pid) and time.monotonic() < deadline:
                time.sleep(0.02)
            if not _group_alive(proc.pid):
                return
        except subprocess.TimeoutExpired:
            continue


def _group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
        return True
    except (ProcessLookupError, PermissionError):
        return False


def check_viewer(mode: str = "native", port: int = DEFAULT_PORT) -> str:
    """The viewer binary to run for ``mode``; raises :class:`ViewerError` when there is no display
    for a native window or no binary (both known before anything starts)."""
    if mode not in MODES:
        raise ViewerError(f"--view: mode must be one of {MODES}, got {mode!r}")
    if mode == "native" and not has_display():
        raise ViewerError(no_display_message(port))
    binary = find_viewer()
    if binary is None:
        raise ViewerError(f"--view: the rerun viewer ('rerun') is neither on PATH nor next to {sys.executable}; "
                          "install it with: pip install 'poseaug-stream[viz]' (rerun-sdk ships it), or record the "
                          "view with --rrd FILE")
    return binary


def start_viewer(mode: str = "native", bind: str = "127.0.0.1", port: int = DEFAULT_PORT,
                 web_port: int = DEFAULT_WEB_PORT, binary: str | None = None,
                 timeout_s: float = START_TIMEOUT_S) -> ViewerProcess:
    """Start the viewer (see the module docstring); raises :class:`ViewerError`."""
    binary = binary or check_viewer(mode, port)
    host = _connect_host(bind)
    url = f"rerun+http://{'[' + host + ']' if ':' in host else host}:{port}/proxy"
    web_url = f"http://{host}:{web_port}" if mode == "web" else None
    if _accepts(host, port):
        # rerun's own spawn() does the same: a viewer already listening is reused
        log.info("rerun: a viewer already listens on %s:%d; logging to it", host, port)
        return ViewerProcess(url, port, bind, web_url=web_url)
    args = [binary, "--port", str(port), "--bind", bind, "--memory-limit", "75%"]
    if mode == "web":
        args += ["--serve-web", "--web-viewer-port", str(web_port)]
    env = {**os.environ, "RERUN_APP_ONLY": "true"}  # what rerun-sdk's spawn sets: no analytics prompt
    out = tempfile.TemporaryFile()
    try:
        # its own session: a native window outlives the capture (detached, as rerun-sdk does) and a
        # web server is stopped as one process group
        proc = subprocess.Popen(args, stdin=subprocess.DEVNULL, stdout=out, stderr=subprocess.STDOUT, env=env,
                                start_new_session=True)
    except OSError as exc:
        out.close()
        raise ViewerError(f"--view: cannot start {binary}: {exc}") from None
    with out:
        deadline = time.monotonic() + timeout_s
        grace_end = None
        while True:
            code = proc.poll()
            if code is not None:
                raise ViewerError(f"--view: the rerun viewer exited at start (code {code}): {_last_line(out)}")
            if _accepts(host, port):
                # the viewer listens first and opens its window next: one that cannot (an X
                # display that is named but not reachable) exits ~50 ms after listening
                if mode == "native" and grace_end is None:
                    grace_end = time.monotonic() + NATIVE_GRACE_S
                if grace_end is None or time.monotonic() >= grace_end:
                    break
            if time.monotonic() > deadline:
                _stop_group(proc)
                raise ViewerError(f"--view: the rerun viewer did not listen on {host}:{port} within "
                                  f"{timeout_s:g} s: {_last_line(out)}")
            time.sleep(0.05)
    if is_loopback(bind):
        log.info("rerun viewer listening on %s:%d%s", bind, port, f", web viewer at {web_url}" if web_url else "")
    else:
        log.warning("rerun viewer listening on %s:%d: open to the network (--bind)", bind, port)
    return ViewerProcess(url, port, bind, proc, web_url, stop_at_close=(mode == "web"))
