"""Latency statistics of the live loop: the whole path and each stage of it, in bounded memory.

:class:`LatencyHistogram` keeps log-spaced bins, so percentiles stay within ~2.3 % at any run
length. :class:`StageLatency` is what the loop stamps per frame: one row of ``perf_counter``
stamps written into a preallocated ring (no allocation per frame: a frame costs a few float
stores), folded into one histogram per stage, vectorised, whenever the ring is full or the
statistics are read. The stages are contiguous, so per frame they add up to the total::

    arrival_s (the read that completed the frame's bytes returned)
      -> decode   the chunk through the decoder (and the raw-bytes listener)
      -> queue    frames of the same chunk handled before this one, the loop's own overhead
      -> calibrate  accounting, site order, checks, clock, calibration, model input
      -> infer    the model step (every output of the frame: a gap fill steps it more than once)
      -> sinks    every sink's write
    = total (byte arrival to pose out)
"""

from __future__ import annotations

import math

import numpy as np

#: The stages of :class:`StageLatency`, in order; they add up to ``total``.
STAGES = ("decode", "queue", "calibrate", "infer", "sinks")


class LatencyHistogram:
    """Bounded-memory latency statistics: log-spaced bins (100 per decade, 1 us .. 100 s), so
    percentiles are within ~2.3 % at any run length; exact count, mean and max."""

    PER_DECADE = 100
    LO_S, HI_S = 1e-6, 100.0

    def __init__(self) -> None:
        self.nbins = int(round(math.log10(self.HI_S / self.LO_S) * self.PER_DECADE)) + 2
        self.counts = np.zeros(self.nbins, np.int64)
        self.count = 0
        self.total = 0.0
        self.max = 0.0
        self.recent = np.zeros(256)  # last 256, for a live display

    def _bin(self, seconds: float) -> int:
        x = max(seconds, self.LO_S * 0.5)
        return min(self.nbins - 1, max(0, int(math.log10(x / self.LO_S) * self.PER_DECADE) + 1))

    def add(self, seconds: float) -> None:
        self.counts[self._bin(seconds)] += 1
        self.recent[self.count % len(self.recent)] = seconds
        self.count += 1
        self.total += seconds
        self.max = max(self.max, seconds)

    def add_many(self, seconds: np.ndarray) -> None:
        """:meth:`add` for every value of a 1-d array (same bins, one vectorised pass)."""
        x = np.asarray(seconds, dtype=np.float64)
        if x.size == 0:
            return
        b = np.floor(np.log10(np.maximum(x, self.LO_S * 0.5) / self.LO_S) * self.PER_DECADE).astype(np.int64) + 1
        self.counts += np.bincount(np.clip(b, 0, self.nbins - 1), minlength=self.nbins)
        r = len(self.recent)
        tail = x[-r:]
        idx = (self.count + len(x) - len(tail) + np.arange(len(tail))) % r
        self.recent[idx] = tail
        self.count += int(x.size)
        self.total += float(x.sum())
        self.max = max(self.max, float(x.max()))

    def percentile(self, p: float) -> float | None:
        """The ``p``-th percentile in seconds (bin centre), None when empty."""
        if self.count == 0:
            return None
        rank = p / 100.0 * (self.count - 1)
        b = int(np.searchsorted(np.cumsum(self.counts), rank + 1))
        if b == 0:
            return self.LO_S
        lo = self.LO_S * 10 ** ((b - 1) / self.PER_DECADE)
        hi = self.LO_S * 10 ** (b / self.PER_DECADE)
        return math.sqrt(lo * hi)

    def recent_percentile(self, p: float) -> float | None:
        n = min(self.count, len(self.recent))
        return float(np.percentile(self.recent[:n], p)) if n else None

    def as_json(self) -> dict:
        """count, p50/p99/max/mean in milliseconds (None when empty)."""
        def ms(v):
            return None if v is None else round(v * 1e3, 4)

        return {"count": self.count, "p50_ms": ms(self.percentile(50)), "p99_ms": ms(self.percentile(99)),
                "max_ms": ms(self.max if self.count else None),
                "mean_ms": ms(self.total / self.count if self.count else None)}


class StageLatency:
    """Per-frame stamps of the live loop's stages (module docstring), folded into histograms.

    :meth:`stamp` takes the six host times of one frame (``perf_counter`` seconds): arrival,
    decoded, started, calibrated, inferred, sunk. ``capacity`` rows are kept before a fold
    (4096: ~68 s at 60 Hz; a fold is one vectorised pass, ~0.1 ms).
    """

    def __init__(self, capacity: int = 4096) -> None:
        if capacity < 1:
            raise ValueError("capacity must be >= 1")
        self._rows = np.empty((int(capacity), len(STAGES) + 1), np.float64)
        self._n = 0
        self.stages = {name: LatencyHistogram() for name in STAGES}
        self.total = LatencyHistogram()

    def stamp(self, arrival_s: float, decoded_s: float, started_s: float, calibrated_s: float, inferred_s: float,
              sunk_s: float) -> None:
        row = self._rows[self._n]
        row[0], row[1], row[2], row[3], row[4], row[5] = (arrival_s, decoded_s, started_s, calibrated_s, inferred_s,
                                                          sunk_s)
        self._n += 1
        if self._n == len(self._rows):
            self.fold()

    def fold(self) -> None:
        """Move the stamped rows into the histograms (called when the ring is full and on read)."""
        n, self._n = self._n, 0
        if not n:
            return
        rows = self._rows[:n]
        d = np.diff(rows, axis=1)
        for i, name in enumerate(STAGES):
            self.stages[name].add_many(d[:, i])
        self.total.add_many(rows[:, -1] - rows[:, 0])

    @property
    def count(self) -> int:
        return self.total.count + self._n

    def as_json(self) -> dict:
        """``{"total": {...}, "decode": {...}, ...}``: count, p50/p99/max/mean ms of each."""
        self.fold()
        return {"total": self.total.as_json(), **{k: h.as_json() for k, h in self.stages.items()}}
