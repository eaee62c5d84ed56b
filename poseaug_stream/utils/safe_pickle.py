"""A restricted unpickler for the few pickles this toolkit has to read (SMPL ``.pkl``, DIP-IMU).

``pickle.load`` runs whatever callable a file names, so an untrusted ``.pkl`` can execute code.
:func:`safe_load_pickle` resolves globals through an allow-list instead: builtin containers,
numpy arrays/dtypes/scalars (``numpy.core`` names of old files and ``numpy._core`` names of numpy
2), ``_codecs.encode`` restricted to latin-1 (how Python 3 writes ``bytes`` at protocol 2),
``copyreg._reconstructor`` only for the stand-in classes below, scipy CSC/CSR matrices, and
chumpy objects. Nothing outside the list is imported or called.

Two stand-ins replace classes we must not (or cannot) import. SciPy sparse matrices are
unpickled into :class:`SparseState` (the pickled ``__dict__``: ``_shape``, ``indices``, ``indptr``,
``data``) and then rebuilt as real ``scipy.sparse`` matrices through their public constructor
with a full format check. Chumpy objects (the SMPL ``.pkl`` stores e.g. ``shapedirs`` as a
``chumpy.ch.Ch``) become :class:`ChumpyArray`: chumpy's ``Ch.__getstate__`` pickles the instance
``__dict__`` minus ``_parents`` and ``_cache``, and a plain ``Ch`` keeps its value in ``x``
(``Ch.compute_r`` returns ``self.x``; see mattloper/chumpy ``chumpy/ch.py``). Derived chumpy
expressions (``ch_ops``, ``reordering``) have no ``x``; they load, but asking for their array
raises ``ValueError`` because evaluating them would need chumpy itself.
"""

from __future__ import annotations

import _compat_pickle
import collections
import io
import pickle
import struct
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
import scipy.sparse as sp

from poseaug_stream.errors import InputError
from poseaug_stream.utils.input_files import DEFAULT_MAX_BYTES, read_input_bytes

try:  # numpy >= 2 keeps the implementation in numpy._core; numpy.core is a deprecated alias
    from numpy._core import multiarray as _np_multiarray
    from numpy._core import numeric as _np_numeric
except ImportError:  # pragma: no cover - numpy 1.x
    from numpy.core import multiarray as _np_multiarray  # type: ignore[no-redef]
    from numpy.core import numeric as _np_numeric  # type: ignore[no-redef]


class ChumpyArray:
    """Stand-in for a pickled chumpy object: keeps its state, exposes the array it holds.

    Attributes:
        chumpy_class: the pickled class, e.g. ``"chumpy.ch.Ch"``.
        state: the pickled ``__dict__`` (``x`` holds the value of a plain ``Ch``).
    """

    chumpy_class = "chumpy.?"

    def __new__(cls, *args: Any, **kwargs: Any) -> "ChumpyArray":
        obj = object.__new__(cls)
        obj.state = {}
        return obj

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        # Called only when a pickle REDUCEs the class; the value always arrives via BUILD.
        pass

    def __setstate__(self, state: Any) -> None:
        self.state = dict(state) if isinstance(state, dict) else {"_raw_state": state}

    @property
    def value(self) -> np.ndarray:
        """The stored array (float64, as chumpy keeps it); ``ValueError`` for derived expressions."""
        obj, seen = self, set()
        while isinstance(obj, ChumpyArray):  # a Ch may hold another Ch as its value: follow, without recursion
            if id(obj) in seen:
                raise ValueError(f"{self.chumpy_class} holds itself as its value (a cycle of chumpy objects), "
                                 "not a stored array")
            seen.add(id(obj))
            if "x" not in obj.state:
                terms = sorted(str(k) for k in obj.state if not str(k).startswith("_"))
                raise ValueError(
                    f"{obj.chumpy_class} is a chumpy expression (terms {terms[:8]}), not a stored array; "
                    "convert the model once with chumpy installed (e.g. np.array(ch_obj)) and save it as .npz"
                )
            obj = obj.state["x"]
        return np.asarray(obj)

    def __array__(self, dtype: Any = None, copy: Any = None) -> np.ndarray:
        v = self.value
        return v if dtype is None else v.astype(dtype)

    def __repr__(self) -> str:
        return f"ChumpyArray({self.chumpy_class}, keys={sorted(self.state)})"


class SparseState:
    """Stand-in for a pickled scipy sparse matrix; replaced by a real matrix after loading."""

    sparse_format = "csc"
    array_api = False  # True for ``csc_array``/``csr_array``

    def __new__(cls, *args: Any, **kwargs: Any) -> "SparseState":
        obj = object.__new__(cls)
        obj.state = {}
        return obj

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        pass

    def __setstate__(self, state: Any) -> None:
        self.state = dict(state) if isinstance(state, dict) else {}

    def to_scipy(self) -> sp.spmatrix:
        st = self.state
        shape = st.get("_shape", st.get("shape"))
        try:
            shape = tuple(int(n) for n in shape)
            data = np.asarray(st["data"])
            indices = np.asarray(st["indices"])
            indptr = np.asarray(st["indptr"])
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"sparse {self.sparse_format} matrix state is incomplete ({exc})") from exc
        if len(shape) != 2 or not (np.issubdtype(indices.dtype, np.integer) and np.issubdtype(indptr.dtype, np.integer)):
            raise ValueError("sparse matrix state has a bad shape or non-integer indices")
        if not (np.issubdtype(data.dtype, np.number) or data.dtype == np.bool_):
            raise ValueError(f"sparse matrix data has dtype {data.dtype}")
        ctor = {("csc", False): sp.csc_matrix, ("csr", False): sp.csr_matrix,
                ("csc", True): sp.csc_array, ("csr", True): sp.csr_array}[(self.sparse_format, self.array_api)]
        m = ctor((data, indices, indptr), shape=shape)
        m.check_format(full_check=True)  # bounds-checks indices/indptr, so a crafted file cannot index out of range
        return m


def _make_subclass(base: type, module: str, name: str, **attrs: Any) -> type:
    return type(name, (base,), {"__module__": f"poseaug_stream.safe_pickle.{module}", **attrs})


_CHUMPY_MODULES = frozenset({
    "chumpy", "chumpy.ch", "chumpy.ch_ops", "chumpy.reordering", "chumpy.linalg", "chumpy.logic", "chumpy.utils",
})
_SPARSE_CLASSES = {
    # old (SMPL .pkl from Python 2 era scipy) and current private module names
    **{(m, "csc_matrix"): ("csc", False) for m in ("scipy.sparse.csc", "scipy.sparse._csc")},
    **{(m, "csr_matrix"): ("csr", False) for m in ("scipy.sparse.csr", "scipy.sparse._csr")},
    **{(m, "csc_array"): ("csc", True) for m in ("scipy.sparse._csc",)},
    **{(m, "csr_array"): ("csr", True) for m in ("scipy.sparse._csr",)},
}
_class_cache: dict[tuple[str, str], type] = {}


def _stand_in(module: str, name: str) -> type | None:
    key = (module, name)
    if key in _class_cache:
        return _class_cache[key]
    if key in _SPARSE_CLASSES:
        fmt, is_array = _SPARSE_CLASSES[key]
        cls = _make_subclass(SparseState, module, name, sparse_format=fmt, array_api=is_array)
    elif module in _CHUMPY_MODULES and name.isidentifier() and not name.startswith("_"):
        cls = _make_subclass(ChumpyArray, module, name, chumpy_class=f"{module}.{name}")
    else:
        return None
    _class_cache[key] = cls
    return cls


def _latin1_encode(obj: Any, encoding: str = "utf-8", errors: str = "strict") -> bytes:
    """``_codecs.encode`` limited to what Python 3 emits for ``bytes`` at protocols 0-2."""
    if not isinstance(obj, str) or encoding.lower().replace("_", "-") not in ("latin1", "latin-1"):
        raise pickle.UnpicklingError(f"_codecs.encode allowed only for str -> latin1, got {encoding!r}")
    return obj.encode("latin-1", errors)


def _reconstructor(cls: Any, base: Any, state: Any) -> Any:
    """``copyreg._reconstructor`` (protocol 0/1 new-style objects) for the stand-in classes only."""
    if not (isinstance(cls, type) and issubclass(cls, (ChumpyArray, SparseState)) and base is object):
        raise pickle.UnpicklingError(f"copyreg._reconstructor refused for {cls!r} with base {base!r}")
    return cls.__new__(cls)


_ALLOWED: dict[tuple[str, str], Any] = {
    ("builtins", "set"): set, ("builtins", "frozenset"): frozenset, ("builtins", "list"): list,
    ("builtins", "dict"): dict, ("builtins", "tuple"): tuple, ("builtins", "bytes"): bytes,
    ("builtins", "bytearray"): bytearray, ("builtins", "complex"): complex, ("builtins", "object"): object,
    ("collections", "OrderedDict"): collections.OrderedDict,
    ("_codecs", "encode"): _latin1_encode,
    ("copyreg", "_reconstructor"): _reconstructor,
    ("numpy", "ndarray"): np.ndarray, ("numpy", "dtype"): np.dtype,
    **{(m, "_reconstruct"): _np_multiarray._reconstruct for m in ("numpy.core.multiarray", "numpy._core.multiarray")},
    **{(m, "scalar"): _np_multiarray.scalar for m in ("numpy.core.multiarray", "numpy._core.multiarray")},
    **{(m, "_frombuffer"): _np_numeric._frombuffer for m in ("numpy.core.numeric", "numpy._core.numeric")},
}


class _RestrictedUnpickler(pickle.Unpickler):
    def find_class(self, module: str, name: str) -> Any:
        # Overriding find_class also bypasses the base class's Python 2 -> 3 renaming, so apply it here.
        if (module, name) in _compat_pickle.NAME_MAPPING:
            module, name = _compat_pickle.NAME_MAPPING[(module, name)]
        elif module in _compat_pickle.IMPORT_MAPPING:
            module = _compat_pickle.IMPORT_MAPPING[module]
        if (module, name) in _ALLOWED:
            return _ALLOWED[(module, name)]
        cls = _stand_in(module, name)
        if cls is not None:
            return cls
        raise InputError(self.source, None, f"pickle refers to forbidden global {module}.{name}")


# The files we read are a dict of arrays whose chumpy/sparse states are dicts: a few levels.
# Deeper nesting is hostile (the C unpickler builds any depth; walking it must not recurse away).
MAX_NESTING = 64


class _TooDeep(Exception):
    pass


def _rebuild_sparse(obj: Any, seen: dict[int, Any], depth: int = 0) -> Any:
    """Replace every SparseState in a tree of dicts/lists/tuples/chumpy states by a real matrix."""
    if depth > MAX_NESTING:
        raise _TooDeep()
    if isinstance(obj, SparseState):
        key = id(obj)
        if key not in seen:
            seen[key] = obj.to_scipy()
        return seen[key]
    if isinstance(obj, (dict, list, ChumpyArray)) and id(obj) in seen:
        return obj
    if isinstance(obj, dict):
        seen[id(obj)] = obj
        for k in list(obj):
            obj[k] = _rebuild_sparse(obj[k], seen, depth + 1)
    elif isinstance(obj, list):
        seen[id(obj)] = obj
        obj[:] = [_rebuild_sparse(v, seen, depth + 1) for v in obj]
    elif isinstance(obj, tuple):
        return tuple(_rebuild_sparse(v, seen, depth + 1) for v in obj)
    elif isinstance(obj, ChumpyArray):
        seen[id(obj)] = obj
        _rebuild_sparse(obj.state, seen, depth + 1)
    return obj


# What a damaged or hostile stream can make the C unpickler raise besides UnpicklingError.
_LOAD_ERRORS = (pickle.UnpicklingError, EOFError, ValueError, TypeError, AttributeError, IndexError,
                KeyError, struct.error, OverflowError, UnicodeDecodeError, ImportError, MemoryError,
                RecursionError)


def safe_load_pickle(path_or_file: str | Path | BinaryIO, encoding: str = "latin1",
                     max_bytes: int = DEFAULT_MAX_BYTES) -> object:
    """Unpickle a file (path or binary file object) allowing only the globals listed in this module.

    ``encoding="latin1"`` reads Python 2 pickles (SMPL, DIP-IMU) so that numpy's raw array bytes
    survive. Returns the unpickled object with scipy sparse matrices rebuilt and chumpy objects
    as :class:`ChumpyArray`. Raises :class:`InputError` naming the file for a missing file, a
    forbidden global ("pickle refers to forbidden global module.name") or a damaged stream.
    """
    if isinstance(path_or_file, (str, Path)):
        source = str(path_or_file)
        stream: BinaryIO = io.BytesIO(read_input_bytes(path_or_file, max_bytes=max_bytes))
    else:
        source = str(getattr(path_or_file, "name", "<stream>"))
        stream = path_or_file
    unpickler = _RestrictedUnpickler(stream, encoding=encoding)
    unpickler.source = source  # type: ignore[attr-defined]
    try:
        obj = unpickler.load()
        return _rebuild_sparse(obj, {})
    except InputError:
        raise
    except _TooDeep:
        raise InputError(source, None, f"objects nested more than {MAX_NESTING} levels deep; "
                                       "not an SMPL or DIP-IMU pickle") from None
    except _LOAD_ERRORS as exc:
        raise InputError(source, None, f"not a readable pickle ({type(exc).__name__}: {str(exc)[:200]})") from None


__all__ = ["ChumpyArray", "SparseState", "safe_load_pickle"]
