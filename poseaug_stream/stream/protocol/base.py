"""The byte decoder interface shared by our protocol and every commodity-sensor adapter.

Pure (pyserial's ``Packetizer`` idea): bytes in, in any chunking, typed frames out; no port, no
clock, no globals, never raising on bad bytes. Whatever the vendor format, a decoder yields
:class:`~poseaug_stream.stream.protocol.messages.ImuSample` records (quaternions wxyz
sensor-to-world, sensor-frame specific force in m/s^2) and, for our protocol, the other message
types; every outcome is counted in one :class:`~.stats.DecoderStats`.
"""

from __future__ import annotations

import abc

from poseaug_stream.stream.protocol.messages import Frame, MalformedFrame
from poseaug_stream.stream.protocol.sequence import SequenceTracker
from poseaug_stream.stream.protocol.stats import DecoderStats


class Decoder(abc.ABC):
    """``feed(bytes) -> list[frame]``, ``reset()``, ``stats``; subclasses set ``self.stats`` and
    ``self.sequence`` (the one :class:`~.sequence.SequenceTracker` that stamps ``time_us`` on
    every frame it yields, continued over ``reset()`` as a new link)."""

    stats: DecoderStats
    sequence: SequenceTracker

    @abc.abstractmethod
    def feed(self, data: bytes | bytearray | memoryview) -> list[Frame | MalformedFrame]:
        """Decode what ``data`` completes; a partial frame waits for the next call."""

    @abc.abstractmethod
    def reset(self) -> None:
        """Forget partial data and per-connection state (e.g. after reopening the port); keep the
        counters, and tell the sequence tracker that a new link starts."""

    @property
    def pending_bytes(self) -> int:
        """Bytes held for a frame not complete yet (a link lost now would cut it off)."""
        return 0
