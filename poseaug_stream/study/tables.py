"""Reading a TOML config's tables into frozen dataclasses, every error naming the file and the key.

Shared by the single study's config (:mod:`.config`) and the suite's (:mod:`.suite`).
"""

from __future__ import annotations

import copy
import sys
from dataclasses import fields
from pathlib import Path
from typing import Any

from poseaug_stream.errors import InputError
from poseaug_stream.utils.input_files import read_input_text

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - py3.10
    import tomli as tomllib


def merge_tables(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    """``base`` with ``over``'s tables merged key by key (``arms`` and non-table values replace)."""
    out = copy.deepcopy(base)
    for key, value in over.items():
        if key == "arms" or not isinstance(value, dict) or not isinstance(out.get(key), dict):
            out[key] = copy.deepcopy(value)
        else:
            out[key] = {**out[key], **value}
    return out


def build_dataclass(cls, table: dict[str, Any], source: Path, section: str, skip: tuple[str, ...] = ()):
    """``cls(**table)`` with every problem raised as an InputError naming ``section``."""
    if not isinstance(table, dict):
        raise InputError(source, section, f"must be a table, got {type(table).__name__}")
    known = {f.name for f in fields(cls)} - set(skip)
    unknown = sorted(set(table) - known)
    if unknown:
        raise InputError(source, f"{section}.{unknown[0]}", f"unknown setting (known: {', '.join(sorted(known))})")
    kwargs = {k: (tuple(v) if isinstance(v, list) else v) for k, v in table.items()}
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as exc:
        raise InputError(source, section, str(exc)) from None


def resolve_path(base: Path, text: str) -> str:
    """``text`` as an absolute path, relative to ``base`` when it is relative."""
    p = Path(text).expanduser()
    return str(p if p.is_absolute() else (base / p).resolve())


def read_config_file(path: str | Path) -> dict[str, Any]:
    """The parsed TOML of a study config file (errors name the file)."""
    path = Path(path)
    try:
        return tomllib.loads(read_input_text(path, what="config file"))
    except tomllib.TOMLDecodeError as exc:
        raise InputError(path, None, f"not valid TOML ({exc})") from None
    except RecursionError:
        raise InputError(path, None, "not valid TOML (nested too deeply)") from None


__all__ = ["build_dataclass", "merge_tables", "read_config_file", "resolve_path"]
