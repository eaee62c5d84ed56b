"""The sink interface: where pipeline outputs go (programs, files, network, screen).

Same lifecycle as sources: ``open()`` / ``close()`` / ``is_open``, a context manager, and
:class:`~poseaug_stream.errors.NotConnectedError` when written to while closed. ``write(out)``
gets every :class:`~poseaug_stream.stream.pipeline.PoseOutput` in order (filled frames included,
``out.filled`` set). Sinks that want the raw byte stream implement ``write_raw(bytes)``; sinks
that show counters get the pipeline through ``bind(pipeline)`` before ``open()``; ``check()``
reports early what would make ``open()`` fail.
"""

from __future__ import annotations

import abc

from poseaug_stream.errors import NotConnectedError


class Sink(abc.ABC):
    """Base class: subclasses implement ``_write`` and optionally ``_open`` / ``_close``."""

    name = "sink"

    def __init__(self) -> None:
        self._open_flag = False

    @property
    def is_open(self) -> bool:
        return self._open_flag

    def bind(self, pipeline) -> None:
        """Called by the pipeline before ``open()``; the default ignores it."""

    def check(self) -> None:
        """Raise now what would make ``open()`` fail for certain (a missing extra, no display for
        a viewer), so a command can say it before loading a model or opening a device. The
        default has nothing to check."""

    def open(self) -> None:
        if self._open_flag:
            return
        self._open()
        self._open_flag = True

    def close(self) -> None:
        if not self._open_flag:
            return
        try:
            self._close()
        finally:
            self._open_flag = False

    def write(self, out) -> None:
        if not self._open_flag:
            raise NotConnectedError(f"{self.name}: write() before open() (or after close())")
        self._write(out)

    def _open(self) -> None:
        pass

    def _close(self) -> None:
        pass

    @abc.abstractmethod
    def _write(self, out) -> None: ...

    def __enter__(self) -> "Sink":
        self.open()
        return self

    def __exit__(self, *exc) -> None:
        self.close()
