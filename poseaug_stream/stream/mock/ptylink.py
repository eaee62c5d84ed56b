"""The stable path a mock device publishes for its pseudo-terminal, and stopping a device process.

Every mock device (the Python one, the C virtual device, the emulated firmware) gets a pty whose
``/dev/pts/N`` changes each run; ``--link PATH`` is a symlink to it that ``poseaug stream --serial
PATH`` can be given every time. The link is replaced atomically, so a host that opens it never
sees it missing or half-made.
"""

from __future__ import annotations

import os
import subprocess


def publish_link(link: str | os.PathLike, port: str) -> None:
    """Point the symlink ``link`` at ``port`` (atomically replacing what was there)."""
    link = os.fspath(link)
    tmp = f"{link}.{os.getpid()}.tmp"
    if os.path.lexists(tmp):
        os.unlink(tmp)
    os.symlink(port, tmp)
    os.replace(tmp, link)


def remove_link(link: str | os.PathLike | None, port: str | None) -> None:
    """Remove ``link`` if it still points at ``port`` (a newer device may have taken it over)."""
    if link and port and os.path.islink(link) and os.readlink(link) == port:
        os.unlink(link)


def stop_process(proc: subprocess.Popen | None, grace_s: float = 5.0) -> None:
    """SIGTERM, then SIGKILL after ``grace_s``; returns once the process is gone."""
    if proc is None or proc.poll() is not None:
        return
    proc.terminate()
    try:
        proc.wait(grace_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(grace_s)
