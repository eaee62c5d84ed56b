"""Reading our versioned ``.npz`` files with errors that name the file and the field.

Every format of ours (motion, IMU, ...) is an ``.npz`` without pickled objects that carries a
``format`` name and a ``schema_version``; these helpers do the shared part of reading one.
Nothing here ever unpickles, and no message suggests it: numpy's own text for object arrays
("load it unsafely using allow_pickle=") is replaced by what the file is. Each member's
``.npy`` header is checked against the bytes the member holds before it is read, so a
truncated file or one that declares a terabyte array fails with a message, not a MemoryError.
"""

from __future__ import annotations

import contextlib
import math
import zipfile
import zlib
from pathlib import Path
from typing import Iterator

import numpy as np

from poseaug_stream.errors import InputError
from poseaug_stream.utils.input_files import check_input_file

_READ_ERRORS = (ValueError, OSError, zipfile.BadZipFile, EOFError, zlib.error, MemoryError)
_ZIP_MAGIC = (b"PK\x03\x04", b"PK\x05\x06")  # a local file header; an empty archive
_NPY_MAGIC = b"\x93NUMPY"
OUR_FORMATS = ("poseaug_stream.motion ('poseaug motion generate/import')",
               "poseaug_stream.imu ('poseaug imu synth')")
PICKLED = "holds pickled Python objects, which are never loaded (our files store plain arrays)"


def _not_ours(what: str, expected: str) -> str:
    return f"is not one of our formats ({what}); expected {expected}"


@contextlib.contextmanager
def open_npz(path: str | Path, expected: str = "an .npz archive of " + " or ".join(OUR_FORMATS)
             ) -> Iterator[np.lib.npyio.NpzFile]:
    """Open ``path`` with ``allow_pickle=False``; a path that is not a regular file, a file
    that is not a zip archive (``expected`` says what would be) or an unreadable one raises
    InputError."""
    path = check_input_file(path)
    try:
        with open(path, "rb") as fh:
            magic = fh.read(6)
    except OSError as exc:
        raise InputError(path, None, f"cannot read ({exc.strerror or exc})") from None
    if magic.startswith(_NPY_MAGIC):
        raise InputError(path, None, _not_ours("a single .npy array, not an .npz archive", expected))
    if magic[:4] not in _ZIP_MAGIC:
        raise InputError(path, None, _not_ours("not an .npz archive", expected))
    try:
        data = np.load(path, allow_pickle=False)
    except _READ_ERRORS as exc:
        raise InputError(path, None, f"not a readable .npz archive ({_clean(exc)})") from None
    if not isinstance(data, np.lib.npyio.NpzFile):
        raise InputError(path, None, _not_ours("not an .npz archive", expected))
    with data:
        yield data


def _clean(exc: BaseException) -> str:
    """numpy's message without its advice to unpickle."""
    text = str(exc) or type(exc).__name__
    if "allow_pickle" in text or "pickle" in text:
        return PICKLED
    return text.splitlines()[0][:200]


def _check_member(data: np.lib.npyio.NpzFile, path: Path, key: str) -> None:
    """The member's ``.npy`` header: no object dtype, and no more bytes declared than stored."""
    try:
        info = data.zip.getinfo(key + ".npy")
    except KeyError:
        return  # numpy also accepts members without the suffix; np.load reads those itself
    try:
        with data.zip.open(info) as fh:
            version = np.lib.format.read_magic(fh)
            reader = {(1, 0): np.lib.format.read_array_header_1_0, (2, 0): np.lib.format.read_array_header_2_0}
            if version not in reader:
                raise ValueError(f"unsupported .npy version {version}")
            shape, _, dtype = reader[version](fh)
            header = fh.tell()
    except _READ_ERRORS as exc:
        raise InputError(path, key, f"unreadable ({_clean(exc)})") from None
    if dtype.hasobject:
        raise InputError(path, key, PICKLED)
    declared = math.prod(shape) * dtype.itemsize
    if declared > info.file_size - header:
        raise InputError(path, key, f"declares {declared} bytes of {dtype} {shape} but holds {info.file_size - header} "
                                    "(truncated or damaged)")


def npz_field(data: np.lib.npyio.NpzFile, path: str | Path, key: str, finite: bool = False) -> np.ndarray:
    """``data[key]``; a missing, unreadable (truncated), pickled or, with ``finite``, non-finite
    or non-numeric field raises InputError."""
    if key not in data.files:
        raise InputError(path, key, "missing field")
    _check_member(data, Path(path), key)
    try:
        value = data[key]
    except _READ_ERRORS as exc:
        raise InputError(path, key, f"unreadable ({_clean(exc)})") from None
    if finite:
        if not (np.issubdtype(value.dtype, np.number) or value.dtype == np.bool_):
            raise InputError(path, key, f"must be numeric, got dtype {value.dtype}")
        if not np.isfinite(value).all():
            raise InputError(path, key, "contains NaN or Inf")
    return value


def npz_optional(data: np.lib.npyio.NpzFile, path: str | Path, key: str, finite: bool = False) -> np.ndarray | None:
    """``data[key]`` when present, else ``None``."""
    return npz_field(data, path, key, finite) if key in data.files else None


def npz_string(data: np.lib.npyio.NpzFile, path: str | Path, key: str, max_chars: int = 4096) -> str:
    """A text field: a 0-d (or one-element) string array."""
    value = npz_field(data, path, key)
    if value.dtype.kind not in "US" or value.size != 1:
        raise InputError(path, key, f"must be a string, got {value.dtype} {value.shape}")
    item = value.reshape(()).item()
    text = item.decode("utf-8", errors="replace") if isinstance(item, bytes) else str(item)
    if len(text) > max_chars:
        raise InputError(path, key, f"is {len(text)} characters long, more than {max_chars}")
    return text


def npz_number(data: np.lib.npyio.NpzFile, path: str | Path, key: str, positive: bool = False) -> float:
    """A finite scalar number (``positive``: > 0)."""
    value = npz_field(data, path, key)
    if value.size != 1 or not (np.issubdtype(value.dtype, np.number) and not np.issubdtype(value.dtype, np.complexfloating)):
        raise InputError(path, key, f"must be a number, got {value.dtype} {value.shape}")
    x = float(value.reshape(()))
    if not math.isfinite(x) or (positive and x <= 0):
        raise InputError(path, key, f"must be a {'positive' if positive else 'finite'} number, got {x}")
    return x


def npz_int(data: np.lib.npyio.NpzFile, path: str | Path, key: str) -> int:
    """A scalar integer."""
    value = npz_field(data, path, key)
    if value.size != 1 or not np.issubdtype(value.dtype, np.integer):
        raise InputError(path, key, f"must be an integer, got {value.dtype} {value.shape}")
    return int(value.reshape(()))


def npz_format(data: np.lib.npyio.NpzFile, path: str | Path) -> str | None:
    """The ``format`` tag of an ``.npz`` of ours, or None when it has none (an AMASS file, ...)."""
    return npz_string(data, path, "format") if "format" in data.files else None


def check_format(data: np.lib.npyio.NpzFile, path: str | Path, format_name: str, schema_version: int,
                 hint: str = "") -> int:
    """Check the ``format`` and ``schema_version`` fields; returns the file's version."""
    if "format" not in data.files:
        raise InputError(path, "format", f"missing field: {_not_ours('an .npz without a format tag', repr(format_name))}"
                                         f"{hint}")
    fmt = npz_string(data, path, "format")
    if fmt != format_name:
        raise InputError(path, "format", f"expected {format_name!r}, got {fmt[:80]!r}{hint}")
    version = npz_int(data, path, "schema_version")
    if version > schema_version:
        raise InputError(path, "schema_version", f"file is version {version}, this toolkit reads <= {schema_version}")
    if version < 1:
        raise InputError(path, "schema_version", f"must be >= 1, got {version}")
    return version
