"""A writer thread for the sinks that do file or network I/O, so they never hold up a frame.

The live loop hands each output to :meth:`SinkWorker.write` (a put on a bounded queue, a few
microseconds) and goes back to reading; the worker thread writes it to every sink it runs, in
order, raw byte chunks included (:meth:`write_raw` keeps them until the next output or
:meth:`flush_raw`, then they go through the same queue, so a sink sees chunks and outputs in the
order the loop produced them, and the thread is woken once per frame, after the loop's work on
it, not in the middle of decoding it). Nothing is dropped: a full queue
makes the loop wait (counted in ``full_waits``), and :meth:`close` drains the queue before
it returns, so the sinks can be closed after it with every frame written.

A sink's ``OSError`` is counted per sink (``errors``) and warned once, as on the loop's thread;
any other exception is a bug: the worker stops writing to that sink and :meth:`write` /
:meth:`close` re-raise it on the loop's thread.
"""

from __future__ import annotations

import logging
import queue
import threading
import time

from poseaug_stream.stream.latency import LatencyHistogram
from poseaug_stream.stream.sinks.base import Sink

log = logging.getLogger(__name__)

#: Queue length: 10 s at 60 Hz, enough to ride out a slow disk without making the loop wait.
DEFAULT_QUEUE_FRAMES = 600

_STOP = object()


class SinkWorker:
    """Runs ``sinks`` on one writer thread behind a queue of ``max_frames`` items."""

    def __init__(self, sinks: list[Sink], max_frames: int = DEFAULT_QUEUE_FRAMES):
        if max_frames < 1:
            raise ValueError("max_frames must be >= 1")
        self.sinks = list(sinks)
        self._queue: queue.Queue = queue.Queue(maxsize=int(max_frames))
        self._thread: threading.Thread | None = None
        self._failure: BaseException | None = None
        self._warned: set[str] = set()
        self._raw: list[bytes] = []  # chunks read since the last put (the loop's thread only)
        self.errors: dict[str, int] = {}
        self.written = 0  # outputs written to every sink
        self.full_waits = 0
        self.max_depth = 0
        #: arrival of the frame's bytes -> the last of these sinks wrote it (the pose as sent)
        self.done = LatencyHistogram()

    @property
    def names(self) -> list[str]:
        return [s.name for s in self.sinks]

    def start(self) -> None:
        if self._thread is None:
            self._thread = threading.Thread(target=self._work, name="sinks", daemon=True)
            self._thread.start()

    def write(self, out, arrival_s: float) -> None:
        """Queue one output, after the raw chunks read before it (``arrival_s``: when its bytes
        were read, for :attr:`done`)."""
        self.flush_raw()
        self._put(("pose", out, arrival_s))

    def write_raw(self, data: bytes) -> None:
        """Keep a raw chunk for the next :meth:`write` or :meth:`flush_raw` (no wake-up now)."""
        self._raw.append(data)

    def flush_raw(self) -> None:
        """Queue the raw chunks kept so far (the loop calls it after each read's frames)."""
        if self._raw:
            chunks, self._raw = self._raw, []
            for data in chunks:
                self._put(("raw", data, 0.0))

    def _put(self, item) -> None:
        self._raise_failure()
        try:
            self._queue.put_nowait(item)
        except queue.Full:
            self.full_waits += 1
            self._queue.put(item)  # wait: a frame is never dropped
        depth = self._queue.qsize()
        if depth > self.max_depth:
            self.max_depth = depth

    def close(self) -> None:
        """Write everything queued, stop the thread (the sinks stay open: their owner closes them)."""
        if self._thread is not None:
            self.flush_raw()
            self._queue.put(_STOP)
            self._thread.join()
            self._thread = None
        self._raise_failure()

    def as_json(self) -> dict:
        return {"sinks": self.names, "written": self.written, "full_waits": self.full_waits,
                "max_queue": self.max_depth, "errors": dict(self.errors), "done_ms": self.done.as_json()}

    def _raise_failure(self) -> None:
        if self._failure is not None:
            exc, self._failure = self._failure, None
            raise exc

    def _work(self) -> None:
        broken: set[str] = set()
        while True:
            item = self._queue.get()
            if item is _STOP:
                return
            kind, payload, arrival_s = item
            for sink in self.sinks:
                if sink.name in broken:
                    continue
                try:
                    if kind == "pose":
                        sink.write(payload)
                    else:
                        sink.write_raw(payload)
                except OSError as exc:  # a network or disk hiccup must not stop the capture
                    self.errors[sink.name] = self.errors.get(sink.name, 0) + 1
                    if sink.name not in self._warned:
                        self._warned.add(sink.name)
                        log.warning("sink %s failed (%s); counting further errors", sink.name, exc)
                except Exception as exc:  # a bug in a sink: stop feeding it, re-raised on the loop's thread
                    broken.add(sink.name)
                    self._failure = exc
            if kind == "pose":
                self.written += 1
                self.done.add(time.perf_counter() - arrival_s)
