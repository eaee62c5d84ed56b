"""The one gate every input file goes through before it is opened: say what is there instead.

``Path.is_file()`` is False for a missing path, a directory, a FIFO and a device alike, so
"no such file" used to be reported for all four; and opening a FIFO blocks until a writer
appears, reading ``/dev/zero`` never ends. :func:`check_input_file` looks with ``os.stat``
(which opens nothing) and raises one :class:`InputError` naming the path and what it is.
:func:`read_input_bytes` / :func:`read_input_text` then read a regular file with a size cap, so
a file that grows while it is read (or lies about its size) cannot exhaust memory either.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from poseaug_stream.errors import InputError

# Text inputs of ours (BVH, JSON, TOML) are megabytes; a BVH of an hour at 120 Hz with 100
# joints is ~300 MB. Callers with bigger legitimate files pass their own cap.
DEFAULT_MAX_BYTES = 1 << 30


def _kind(mode: int) -> str | None:
    """What a non-regular file is, in words (None for a regular file)."""
    if stat.S_ISREG(mode):
        return None
    if stat.S_ISDIR(mode):
        return "is a directory"
    if stat.S_ISFIFO(mode):
        return "is not a regular file (FIFO)"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "is a device"
    if stat.S_ISSOCK(mode):
        return "is not a regular file (socket)"
    return "is not a regular file"


def check_input_file(path: str | Path, what: str = "file") -> Path:
    """``path`` as a Path when it is an existing regular file (symlinks followed), else
    :class:`InputError`: "no such {what}", "is a directory", "is not a regular file (FIFO)",
    "is a device", "permission denied". Opens nothing, so it never blocks."""
    path = Path(path)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise InputError(path, None, f"no such {what}") from None
    except NotADirectoryError:
        raise InputError(path, None, f"no such {what} (a parent is not a directory)") from None
    except PermissionError:
        raise InputError(path, None, "permission denied") from None
    except OSError as exc:  # ELOOP, ENAMETOOLONG, ...
        raise InputError(path, None, f"cannot open ({exc.strerror or exc})") from None
    kind = _kind(st.st_mode)
    if kind is not None:
        raise InputError(path, None, kind)
    return path


def read_input_bytes(path: str | Path, max_bytes: int = DEFAULT_MAX_BYTES, what: str = "file") -> bytes:
    """The bytes of a regular file (see :func:`check_input_file`); more than ``max_bytes``
    raises InputError instead of reading on."""
    path = check_input_file(path, what)
    try:
        # O_NONBLOCK: if the path was swapped for a FIFO after the check, open does not wait
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
        with os.fdopen(fd, "rb") as fh:
            kind = _kind(os.fstat(fh.fileno()).st_mode)
            if kind is not None:
                raise InputError(path, None, kind)
            data = fh.read(max_bytes + 1)
    except PermissionError:
        raise InputError(path, None, "permission denied") from None
    except OSError as exc:
        raise InputError(path, None, f"cannot read ({exc.strerror or exc})") from None
    if len(data) > max_bytes:
        raise InputError(path, None, f"is larger than {max_bytes} bytes, more than any file of this kind")
    return data


def read_input_text(path: str | Path, max_bytes: int = DEFAULT_MAX_BYTES, what: str = "file",
                    errors: str = "strict") -> str:
    """The UTF-8 text of a regular file (see :func:`read_input_bytes`); undecodable bytes raise
    InputError naming the offset unless ``errors="replace"``."""
    data = read_input_bytes(path, max_bytes, what)
    try:
        return data.decode("utf-8", errors=errors)
    except UnicodeDecodeError as exc:
        raise InputError(path, None, f"is not UTF-8 text (byte {exc.start}: {data[exc.start:exc.start + 1]!r})") from None


__all__ = ["DEFAULT_MAX_BYTES", "check_input_file", "read_input_bytes", "read_input_text"]
