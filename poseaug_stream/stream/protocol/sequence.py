"""Sequence numbers and the device clock, tracked in one place for every decoder and link.

One :class:`SequenceTracker` per sender, owned by its decoder (our protocol's and each adapter's),
sees every frame with a valid checksum in arrival order, over all the connections of a source:
a source keeps its decoder across reconnects and calls ``reset()``, which marks a new link here.
It drops duplicates, counts gaps (dropped frames), reordering and wraps, and unwraps the u32
device clock into ``time_us``, monotonic across wraps, reconnects and device restarts. The
pipeline uses that ``time_us`` as it is. The vectorised :func:`~.capture.decode_capture` applies
the same rules (continuing from a tracker's state) and yields the same counters on the same bytes.
"""

from __future__ import annotations

from poseaug_stream.stream.protocol.stats import DecoderStats


class SequenceTracker:
    """Sequence and clock bookkeeping over the frames of one sender, in arrival order.

    With ``d = (seq - last - 1) mod 2^16``: d == 0 is in order; 0 < d < 2^15 is a gap of d
    dropped frames; seq == last is a duplicate (to drop); anything else is a late (out-of-order)
    frame, kept but not moving ``last``. A forward step to a smaller seq is a wrap. Time: each
    kept frame adds the signed 32-bit difference of its timestamp to the previous kept one.

    Across connections (:meth:`new_link`), the first frame of the new link is checked first: a
    clock that went back means the device restarted (``device_restarts``): its numbering says
    nothing about what was lost, so the count starts over while ``time_us`` stays monotonic. A
    seq jump beyond the u16 half range (32768 frames: 9 min at 60 Hz) with the clock moving on is
    a long outage (``long_gaps``), sized from the clock at ``rate_hz`` (None: not sized).
    """

    def __init__(self, rate_hz: float | None = None) -> None:
        self.rate_hz = rate_hz
        self.last_seq: int | None = None
        self.last_ts = 0
        self.time_us = 0  # unwrapped clock of the current numbering (before the restart offset)
        self._offset_us = 0
        self._last_out_us: int | None = None
        self._new_link = False

    def new_link(self) -> None:
        """The next frame comes over a new connection (the device may have restarted meanwhile)."""
        self._new_link = True

    def step(self, seq: int, ts: int, stats: DecoderStats) -> int | None:
        """Account for one frame; returns its unwrapped time in us, or None for a duplicate."""
        if self._new_link:
            self._new_link = False
            if self.last_seq is not None:
                t = self._link_change(seq, ts, stats)
                if t is not None:
                    return t
        t = self._step(seq, ts, stats)
        if t is None:
            return None
        t += self._offset_us
        self._last_out_us = t
        return t

    def _link_change(self, seq: int, ts: int, stats: DecoderStats) -> int | None:
        """A time for a long outage, None otherwise (a restart only resets the numbering)."""
        d = (seq - self.last_seq - 1) & 0xFFFF
        dt = ((ts - self.last_ts + 0x80000000) & 0xFFFFFFFF) - 0x80000000
        if dt < 0:
            stats.device_restarts += 1
            self._offset_us = (self._last_out_us or 0) + 1 - ts
            self.last_seq = None
            return None
        rate = self.rate_hz
        if rate and (d >= 0x8000 or dt * rate * 1e-6 - 1 - d > 0x8000):
            # The clock moved on by dt: a long outage, not reordering. The seq counter wrapped
            # k times meanwhile; the clock says how many frames that was (at least).
            k = max(0, int(round((dt * rate * 1e-6 - 1 - d) / 65536.0)))
            stats.seq_gaps += 1
            stats.dropped_frames += d + 65536 * k
            stats.long_gaps += 1
            self.last_seq, self.last_ts, self.time_us = seq, ts, self.time_us + dt
            t = self.time_us + self._offset_us
            self._last_out_us = t
            return t
        return None

    def _step(self, seq: int, ts: int, stats: DecoderStats) -> int | None:
        if self.last_seq is None:
            self.last_seq, self.last_ts, self.time_us = seq, ts, ts
            return ts
        d = (seq - self.last_seq - 1) & 0xFFFF
        if d == 0xFFFF:
            stats.duplicates += 1
            return None
        if d < 0x8000:
            if d:
                stats.seq_gaps += 1
                stats.dropped_frames += d
            if seq < self.last_seq:
                stats.seq_wraps += 1
            self.last_seq = seq
        else:
            stats.out_of_order += 1
        dt = ((ts - self.last_ts + 0x80000000) & 0xFFFFFFFF) - 0x80000000
        if dt > 0 and ts < self.last_ts:
            stats.timestamp_wraps += 1
        self.time_us += dt
        self.last_ts = ts
        return self.time_us
