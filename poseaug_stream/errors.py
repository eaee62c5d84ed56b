"""Typed errors shared by every layer.

Library code raises these; the CLI turns them into a one-line message and a non-zero exit.
"""

from __future__ import annotations

from pathlib import Path


class PoseaugError(Exception):
    """Base class of every error this package raises on purpose."""


class InputError(PoseaugError):
    """Bad input data: names the file (or source) and the field that is wrong."""

    def __init__(self, source: str | Path | None, field: str | None, reason: str):
        self.source = None if source is None else str(source)
        self.field = field
        self.reason = reason
        parts = [p for p in (self.source, field) if p]
        prefix = ": ".join(parts)
        super().__init__(f"{prefix}: {reason}" if prefix else reason)


class NotConnectedError(PoseaugError):
    """A device, source or sink was used before ``open()`` or after ``close()``."""


class MissingExtraError(PoseaugError, ImportError):
    """An optional dependency is missing; the message says which extra installs it."""

    def __init__(self, package: str, extra: str):
        super().__init__(
            f"{package} is not installed; install it with: pip install 'poseaug-stream[{extra}]'"
        )
