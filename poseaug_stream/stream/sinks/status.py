"""The one-line terminal status: rate, latency, drops, CRC errors, reconnects.

``\r``-updated at most ``hz`` times a second on a terminal; on a pipe or log file one plain line
every ``log_every_s``. ``extra()`` adds caller text (the demo adds its running pose error).
"""

from __future__ import annotations

import sys
import time
from typing import Callable, TextIO

from poseaug_stream.stream.sinks.base import Sink


def format_status(stats: dict, extra: str = "") -> str:
    """One line from :meth:`Pipeline.stats_json`-style counters (missing values shown as -)."""
    def f(v, fmt):
        return "-" if v is None else format(v, fmt)

    text = (f"{f(stats.get('rate_hz'), '5.1f')} Hz | latency p50 {f(stats.get('latency_p50_ms'), '.2f')} "
            f"p99 {f(stats.get('latency_p99_ms'), '.2f')} ms | frames {stats.get('frames', 0)} | "
            f"drops {stats.get('dropped', 0)} | crc {stats.get('crc_errors', 0)} | "
            f"reconnects {stats.get('reconnects', 0)}")
    return f"{text} | {extra}" if extra else text


class StatusLine(Sink):
    """Writes :func:`format_status` of the stream's live counters (from the description it is
    opened with) to ``stream`` (stderr)."""

    name = "status"

    def __init__(self, stream: TextIO | None = None, hz: float = 4.0, log_every_s: float = 5.0,
                 extra: Callable[[], str] | None = None):
        super().__init__()
        self.stream = stream or sys.stderr
        self.period = 1.0 / hz
        self.log_every_s = log_every_s
        self.extra = extra
        self._last = 0.0
        self.lines = 0

    def _line(self) -> str:
        stats = self.description.live_stats() if self.description is not None else {}
        return format_status(stats, self.extra() if self.extra else "")

    def _write(self, out) -> None:
        now = time.perf_counter()
        tty = getattr(self.stream, "isatty", lambda: False)()
        if now - self._last < (self.period if tty else self.log_every_s):
            return
        self._last = now
        line = self._line()
        self.stream.write(("\r" + line + "\x1b[K") if tty else line + "\n")
        self.stream.flush()
        self.lines += 1

    def _close(self) -> None:
        tty = getattr(self.stream, "isatty", lambda: False)()
        if self.description is not None:
            self.stream.write(("\r" if tty else "") + self._line() + ("\x1b[K\n" if tty else "\n"))
            self.stream.flush()
