"""Single-threaded BLAS while a sequence is optimised.

Stage 2 does thousands of small (75 x 75) dense operations per second; BLAS threads do not help
at that size, and on a loaded machine their spinning makes LAPACK calls 10-100x slower (measured:
a 75 x 70 Cholesky solve, 0.1 ms single-threaded, 13 ms with two threads next to another busy
process). Parallelism comes from one sequence per core (:mod:`.executors`) instead.

Uses ``threadpoolctl`` when it is installed; otherwise, on Linux, the OpenBLAS libraries that
numpy and scipy load (found in ``/proc/self/maps``) are asked directly through their
``*_set_num_threads`` entry points. Anything else: no change.
"""

from __future__ import annotations

import contextlib
import ctypes
import logging
import os
from functools import lru_cache
from typing import Iterator

log = logging.getLogger(__name__)

# (getter, setter) symbol pairs of the OpenBLAS builds numpy and scipy wheels ship.
_SYMBOLS = (
    ("scipy_openblas_get_num_threads64_", "scipy_openblas_set_num_threads64_"),
    ("scipy_openblas_get_num_threads", "scipy_openblas_set_num_threads"),
    ("openblas_get_num_threads64_", "openblas_set_num_threads64_"),
    ("openblas_get_num_threads", "openblas_set_num_threads"),
)


@lru_cache(maxsize=None)
def _openblas_controls(paths: tuple[str, ...]) -> tuple[tuple[object, object], ...]:
    out = []
    for path in paths:
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for get_name, set_name in _SYMBOLS:
            get, set_ = getattr(lib, get_name, None), getattr(lib, set_name, None)
            if get is not None and set_ is not None:
                get.restype = ctypes.c_int
                set_.argtypes = [ctypes.c_int]
                out.append((get, set_))
                break
    return tuple(out)


def _loaded_openblas() -> tuple[str, ...]:
    paths = set()
    try:
        with open("/proc/self/maps") as fh:
            for line in fh:
                fields = line.split()
                name = os.path.basename(fields[-1]).lower() if len(fields) >= 6 else ""
                if "openblas" in name and ".so" in name:
                    paths.add(fields[-1])
    except OSError:
        return ()
    return tuple(sorted(paths))


_SCANNED: tuple[str, ...] = ()


def _openblas_paths() -> tuple[str, ...]:
    """:func:`_loaded_openblas`, scanned once per process (numpy's and scipy's libraries, the
    ones stage 2 calls, are loaded by then; reading /proc/self/maps costs ~3 ms, a few
    microseconds per frame of a short sequence)."""
    global _SCANNED
    if not _SCANNED:
        _SCANNED = _loaded_openblas()
    return _SCANNED


@lru_cache(maxsize=None)
def _threadpool_limits():
    """threadpoolctl's ``threadpool_limits``, or None; looked up once (a failed import walks
    sys.path again on every attempt)."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        return None
    return threadpool_limits


@contextlib.contextmanager
def single_threaded_blas() -> Iterator[None]:
    """Limit BLAS to one thread inside the block (restored on exit)."""
    threadpool_limits = _threadpool_limits()
    if threadpool_limits is not None:
        with threadpool_limits(limits=1, user_api="blas"):
            yield
        return
    import numpy  # noqa: F401 - make sure numpy's and scipy's BLAS are loaded before looking
    import scipy.linalg  # noqa: F401

    controls = _openblas_controls(_openblas_paths())
    old = [get() for get, _ in controls]
    for _, set_ in controls:
        set_(1)
    try:
        yield
    finally:
        for (_, set_), n in zip(controls, old):
            set_(n)
