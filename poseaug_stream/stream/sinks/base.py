"""The sink interface: where pipeline outputs go (programs, files, network, screen).

The lifecycle of sources: ``open(description)`` / ``close()`` / ``is_open``, a context manager,
and :class:`~poseaug_stream.errors.NotConnectedError` when written to while closed.
``open`` receives the :class:`~.description.StreamDescription` of what will come (sites, rate,
protocol, model outputs, the run's live counters and calibration), kept as ``self.description``.
``write(out)`` gets every :class:`~poseaug_stream.stream.pipeline.PoseOutput` in order (filled
frames included, ``out.filled`` set); ``write_raw(bytes)`` every chunk the source read (the
default ignores it); ``check()`` reports early what would make ``open()`` fail.
"""

from __future__ import annotations

import abc

from poseaug_stream.errors import NotConnectedError
from poseaug_stream.stream.sinks.description import StreamDescription


class Sink(abc.ABC):
    """Base class: subclasses implement ``_write`` and optionally ``_open`` / ``_close``."""

    name = "sink"
    #: True for sinks whose writes do file or network I/O: the pipeline runs them on its writer
    #: thread (:mod:`.worker`, ``PipelineConfig.sink_thread``) so they never hold up a frame.
    blocking_io = False

    def __init__(self) -> None:
        self._open_flag = False
        self.description: StreamDescription | None = None

    @property
    def is_open(self) -> bool:
        return self._open_flag

    def check(self) -> None:
        """Raise now what would make ``open()`` fail for certain (a missing extra, no display for
        a viewer), so a command can say it before loading a model or opening a device. The
        default has nothing to check."""

    def open(self, description: StreamDescription | None = None) -> None:
        """Start writing the stream ``description`` describes (None: a sink used on its own, which
        then falls back to its constructor's settings)."""
        if self._open_flag:
            return
        self.description = description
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

    def write_raw(self, data: bytes) -> None:
        """A chunk of the raw byte stream, as read (before decoding); the default ignores it."""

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
