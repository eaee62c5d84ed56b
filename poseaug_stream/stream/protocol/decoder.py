"""The incremental host decoder: bytes in (any chunking) -> typed frames out, counted, never raising.

Pure: no port, no clock, no globals (feed it from a serial read loop, a HID reassembler or a
file). The receiver resynchronises at every 0x00 delimiter, so garbage costs at most the frame
it merged with. Every valid frame goes through the decoder's one
:class:`~.sequence.SequenceTracker`, which counts sequence gaps (dropped frames), duplicates
(dropped), reordering and wraps, and unwraps the u32 device clock into ``time_us``, across the
connections of a source (it calls :meth:`StreamDecoder.reset` on each reconnect). The
vectorised :func:`~.capture.decode_capture` applies the same rules and yields the same counters
on the same bytes.
"""

from __future__ import annotations

from poseaug_stream.stream.protocol import framing
from poseaug_stream.stream.protocol.base import Decoder
from poseaug_stream.stream.protocol.messages import (Frame, ImuSample, MalformedFrame, UnknownFrame, check_frame,
                                                     decode_payload)
from poseaug_stream.stream.protocol.sequence import SequenceTracker
from poseaug_stream.stream.protocol.stats import DecoderStats

__all__ = ["DecoderStats", "SequenceTracker", "StreamDecoder"]


class StreamDecoder(Decoder):
    """``feed(bytes) -> list[Frame]`` for a device -> host (or host -> device) byte stream.

    Frames are :class:`ImuSample`, :class:`DeviceInfo`, :class:`Status`, :class:`Ack`,
    :class:`Command` or :class:`UnknownFrame`, each with ``time_us`` set to the unwrapped device
    clock. Bytes after the last delimiter wait for the next call (``pending_bytes``); more than
    one maximal frame of them without a delimiter is discarded as one length error.

    ``yield_malformed``: also return a :class:`MalformedFrame` for each CRC-valid frame with a
    bad payload (counted in ``malformed`` either way, never in ``frames``), so a consumer that
    is told that its seq arrived (the frame is in sequence, so it is not a drop).

    ``track_sequence=False``: no sequence bookkeeping at all (``time_us`` = the raw timestamp,
    duplicates passed on): what a device reading commands wants, since a resent command keeps
    its seq and must be answered again.
    """

    def __init__(self, yield_malformed: bool = False, track_sequence: bool = True) -> None:
        self.yield_malformed = yield_malformed
        self.track_sequence = track_sequence
        self.stats = DecoderStats()
        self.sequence = SequenceTracker()
        self._buf = bytearray()
        self._discarding = False

    @property
    def pending_bytes(self) -> int:
        return len(self._buf)

    def reset(self) -> None:
        """Forget partial data (e.g. after reopening the port); keep counters. The sequence
        tracker carries on with a new link: a restarted device is recognised, and frames lost
        while the link was down are counted."""
        self._buf.clear()
        self._discarding = False
        self.sequence.new_link()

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
        time_us = self.sequence.step(seq, ts, st) if self.track_sequence else ts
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
