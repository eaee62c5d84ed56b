"""One validated reader of model metadata: ONNX ``metadata_props`` and safetensors ``__metadata__``.

Both are string -> string maps that anyone can write, so every value is untrusted text: a key
may be missing, a "JSON" value may not parse, parse to the wrong type, nest a million levels
deep or claim sizes that would allocate terabytes. :class:`MetadataReader` turns each of those
into one :class:`InputError` naming the file and the key, and :func:`check_module_tensors`
compares a file's tensors with the shapes a config implies *without allocating the model*
(built on torch's ``meta`` device), so a config cannot make a loader allocate more than the
file itself holds.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, Callable, Mapping, TypeVar

from poseaug_stream.errors import InputError

T = TypeVar("T")
_MISSING: Any = object()

# Our biggest value is a training history (one JSON row per epoch): ~200 bytes a row.
MAX_VALUE_CHARS = 8 << 20
MAX_KEYS = 1024
_JSON_TYPES = {dict: "a JSON object", list: "a JSON array", str: "a JSON string"}


def _reject_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a number")


def _finite_float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise ValueError(f"number {text} is out of range")
    return value


class MetadataReader:
    """Typed, size-capped access to one file's metadata map.

    >>> meta = MetadataReader(path, fh.metadata())
    >>> meta.require("format", MODEL_FORMAT)
    >>> config = meta.parsed("config", TransPoseConfig.from_json)
    """

    def __init__(self, source: str | Path, meta: Mapping[str, Any] | None, what: str = "metadata"):
        self.source = str(source)
        self.what = what
        meta = {} if meta is None else meta
        if not isinstance(meta, Mapping):
            raise InputError(self.source, what, f"must be a string map, got {type(meta).__name__}")
        if len(meta) > MAX_KEYS:
            raise InputError(self.source, what, f"has {len(meta)} keys, more than {MAX_KEYS}")
        for k, v in meta.items():
            if not isinstance(k, str) or not isinstance(v, str):
                raise InputError(self.source, str(k), f"{what} values must be strings, got {type(v).__name__}")
            if len(v) > MAX_VALUE_CHARS:
                raise InputError(self.source, k, f"is {len(v)} characters, more than {MAX_VALUE_CHARS}")
        self.meta: dict[str, str] = dict(meta)

    def __contains__(self, key: str) -> bool:
        return key in self.meta

    def error(self, key: str, reason: str) -> InputError:
        return InputError(self.source, key, reason)

    def text(self, key: str, default: Any = _MISSING, choices: tuple[str, ...] | None = None) -> str:
        """The raw string at ``key``; missing (without ``default``) or not in ``choices`` raises."""
        if key not in self.meta:
            if default is _MISSING:
                raise self.error(key, f"missing from the {self.what}")
            return default
        value = self.meta[key]
        if choices is not None and value not in choices:
            raise self.error(key, f"must be one of {', '.join(map(repr, choices))}, got {value[:80]!r}")
        return value

    def require(self, key: str, expected: str, hint: str = "") -> None:
        """``key`` must hold exactly ``expected`` (a format tag)."""
        value = self.meta.get(key)
        if value != expected:
            got = "nothing" if value is None else repr(value[:80])
            raise self.error(key, f"expected {expected!r}, got {got}{hint}")

    def integer(self, key: str, default: Any = _MISSING, lo: int | None = None, hi: int | None = None) -> int:
        """A decimal integer within ``[lo, hi]``."""
        if key not in self.meta:
            return self.text(key, default)
        raw = self.meta[key]
        text = raw.strip()
        if not (text.lstrip("+-").isdigit() and len(text) <= 19):
            raise self.error(key, f"must be an integer, got {raw[:80]!r}")
        value = int(text)
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            raise self.error(key, f"must be within [{lo}, {hi}], got {value}")
        return value

    def number(self, key: str, default: Any = _MISSING, lo: float | None = None, hi: float | None = None) -> float:
        """A finite float within ``[lo, hi]``."""
        if key not in self.meta:
            return self.text(key, default)
        raw = self.meta[key]
        try:
            value = _finite_float(raw.strip())
        except ValueError:
            raise self.error(key, f"must be a finite number, got {raw[:80]!r}") from None
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            raise self.error(key, f"must be within [{lo}, {hi}], got {value}")
        return value

    def flag(self, key: str, default: bool = False) -> bool:
        """"true" or "false"."""
        return self.text(key, "true" if default else "false", choices=("true", "false")) == "true"

    def json(self, key: str, default: Any = _MISSING, kind: type | None = dict) -> Any:
        """The JSON value at ``key``, of type ``kind`` (dict, list, str; None: any). NaN,
        Infinity and numbers beyond float range are refused, as are documents nested too deep."""
        if key not in self.meta:
            return self.text(key, default)
        raw = self.meta[key]
        try:
            value = json.loads(raw, parse_constant=_reject_constant, parse_float=_finite_float)
        except RecursionError:
            raise self.error(key, "JSON is nested too deeply") from None
        except ValueError as exc:  # JSONDecodeError is a ValueError
            raise self.error(key, f"not valid JSON ({exc})") from None
        if kind is not None and not isinstance(value, kind):
            raise self.error(key, f"must be {_JSON_TYPES.get(kind, kind.__name__)}, got {type(value).__name__}")
        return value

    def parsed(self, key: str, parse: Callable[[Any], T], default: Any = _MISSING, kind: type | None = dict) -> T:
        """``parse(json value)``; the ValueError/TypeError/KeyError it raises names ``key``."""
        if key not in self.meta and default is not _MISSING:
            return default
        value = self.json(key, kind=kind)
        try:
            return parse(value)
        except InputError:
            raise
        except (ValueError, TypeError, KeyError, OverflowError) as exc:
            raise self.error(key, f"bad value ({exc})") from None


def check_module_tensors(source: str | Path, build: Callable[[], Any], tensors: Mapping[str, Any],
                         field: str = "tensors") -> None:
    """Raise InputError unless ``tensors`` are exactly the floating-point, finite state of the
    module ``build()`` makes, shape for shape. ``build`` runs on torch's ``meta`` device, so a
    config claiming huge sizes allocates nothing."""
    import torch

    with torch.device("meta"):
        module = build()
    want = {k: tuple(v.shape) for k, v in module.state_dict().items()}
    missing = sorted(set(want) - set(tensors))
    unexpected = sorted(set(tensors) - set(want))
    if missing or unexpected:
        raise InputError(source, field, f"do not match the config (missing {_few(missing)}, unexpected {_few(unexpected)})")
    for k, shape in want.items():
        t = tensors[k]
        if tuple(t.shape) != shape:
            raise InputError(source, f"{field}: {k}", f"has shape {tuple(t.shape)}, the config implies {shape}")
        if not t.is_floating_point():
            raise InputError(source, f"{field}: {k}", f"has dtype {t.dtype}, expected floating point")
        if not bool(torch.isfinite(t).all()):
            raise InputError(source, f"{field}: {k}", "contains NaN or Inf")


def _few(names: list[str], n: int = 5) -> str:
    return "[]" if not names else ", ".join(names[:n]) + (f" and {len(names) - n} more" if len(names) > n else "")


__all__ = ["MAX_KEYS", "MAX_VALUE_CHARS", "MetadataReader", "check_module_tensors"]
