"""The incremental host decoder: bytes in (any chunking) -> typed frames out, counted, never raising.

Pure: no port, no clock, no globals (feed it from a serial read loop, a HID reassembler or a
file). The receiver resynchronises at every 0x00 delimiter, so garbage costs at most the frame
it merged with. Every valid frame goes through one :class:`SequenceTracker`, which counts
sequence gaps (dropped frames), duplicates (dropped), reordering and wraps, and unwraps the u32
device clock into ``time_us``. The vectorised :func:`~.capture.decode_capture` applies the same
rules and yields the same counters on the same bytes.
"""

from __future__ import annotations

from poseaug_stream.stream.protocol import framing
from poseaug_stream.stream.protocol.base import Decoder
from poseaug_stream.stream.protocol.messages import (Frame, ImuSample, MalformedFrame, UnknownFrame, check_frame,
                                                     decode_payload)
from poseaug_stream.stream.protocol.stats import DecoderStats

__all__ = ["DecoderStats", "SequenceTracker", "StreamDecoder"]


class SequenceTracker:
    """Sequence and clock bookkeeping over the frames of one sender, in arrival order.

    With ``d = (seq - last - 1) mod 2^16``: d == 0 is in order; 0 < d < 2^15 is a gap of d
    dropped frames; seq == last is a duplicate (to drop); anything else is a late (out-of-order)
    frame, kept but not moving ``last``. A forward step to a smaller seq is a wrap. Time: each
    kept frame adds the signed 32-bit difference of its timestamp to the previous kept one.
    """

    def __init__(self) -> None:
        self.last_seq: int | None = None
        self.last_ts = 0
        self.time_us = 0

    def step(self, seq: int, ts: int, stats: DecoderStats) -> int | None:
        """Account for one frame; returns its unwrapped time in us, or None for a duplicate."""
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


class StreamDecoder(Decoder):
    """``feed(bytes) -> list[Frame]`` for a device -> host (or host -> device) byte stream.

    Frames are :class:`ImuSample`, :class:`DeviceInfo`, :class:`Status`, :class:`Ack`,
    :class:`Command` or :class:`UnknownFrame`, each with ``time_us`` set to the unwrapped device
    clock. Bytes after the last delimiter wait for the next call (``pending_bytes``); more than
    one maximal frame of them without a delimiter is discarded as one length error.

    ``yield_malformed``: also return a :class:`MalformedFrame` for each CRC-valid frame with a
    bad payload (counted in ``malformed`` either way, never in ``frames``), so a consumer that
    tracks sequence numbers itself (the pipeline, across reconnects) sees that its seq arrived.

    ``track_sequence=False``: no sequence bookkeeping at all (``time_us`` = the raw timestamp,
    duplicates passed on): what a device reading commands wants, since a resent command keeps
    its seq and must be answered again.
    """

    def __init__(self, yield_malformed: bool = False, track_sequence: bool = True) -> None:
        self.yield_malformed = yield_malformed
        self.track_sequence = track_sequence
        self.stats = DecoderStats()
        self._buf = bytearray()
        self._discarding = False
        self._seq = SequenceTracker()

    @property
    def pending_bytes(self) -> int:
        return len(self._buf)

    def reset(self) -> None:
        """Forget partial data and sequence state (e.g. after reopening the port); keep counters."""
        self._buf.clear()
        self._discarding = False
        self._seq = SequenceTracker()

    def feed(self, data: bytes | bytearray | memoryview) -> list[Frame | MalformedFrame]:
        out: list[Frame | MalformedFrame] = []
        data = bytes(data)
        st = self.stats
        st.bytes_in += len(data)
        start, n = 0, len(data)
        while start < n:
            z = data.find(0, start)
            if z < 0:
                self._hold(data[start:])
                break
            if self._discarding:
                st.bytes_discarded += z - start
                self._discarding = False
            elif self._buf:
                self._buf += data[start:z]
                chunk = bytes(self._buf)
                self._buf.clear()
                self._chunk(chunk, out)
            elif z > start:
                self._chunk(data[start:z], out)
            start = z + 1
        return out

    def _hold(self, rest: bytes) -> None:
        st = self.stats
        if self._discarding:
            st.bytes_discarded += len(rest)
            return
        if len(self._buf) + len(rest) > framing.MAX_ENCODED_LEN:
            # No frame is this long: drop it now rather than buffer without bound.
            st.frames_seen += 1
            st.length_errors += 1
            st.resyncs += 1
            st.bytes_discarded += len(self._buf) + len(rest)
            self._buf.clear()
            self._discarding = True
            return
        self._buf += rest

    def _chunk(self, chunk: bytes, out: list[Frame | MalformedFrame]) -> None:
        st = self.stats
        st.frames_seen += 1
        if not framing.MIN_FRAME_LEN < len(chunk) <= framing.MAX_ENCODED_LEN:
            st.length_errors += 1
            st.resyncs += 1
            st.bytes_discarded += len(chunk)
            return
        raw = framing.cobs_decode(chunk)
        if raw is None:
            st.cobs_errors += 1
            st.resyncs += 1
            st.bytes_discarded += len(chunk)
            return
        kind, header = check_frame(raw)
        if header is None:
            if kind == "version":
                st.version_errors += 1
                return
            if kind == "crc":
                st.crc_errors += 1
            else:
                st.length_errors += 1
            st.resyncs += 1
            st.bytes_discarded += len(chunk)
            return
        version, msg_type, seq, ts = header
        time_us = self._seq.step(seq, ts, st) if self.track_sequence else ts
        if time_us is None:
            return
        msg = decode_payload(version, msg_type, seq, ts, raw[framing.HEADER_LEN:-framing.CRC_LEN])
        if isinstance(msg, MalformedFrame):
            st.count_malformed(msg.key)
            if self.yield_malformed:
                object.__setattr__(msg, "time_us", time_us)
                out.append(msg)
            return
        if isinstance(msg, UnknownFrame):
            st.unknown_type += 1
        if isinstance(msg, ImuSample):
            msg.time_us = time_us
        else:
            object.__setattr__(msg, "time_us", time_us)  # frozen dataclasses: set once, here
        st.frames += 1
        st.count_type(msg_type)
        out.append(msg)
