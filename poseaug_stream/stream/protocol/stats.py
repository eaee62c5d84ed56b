"""The one counter record of every byte decoder (our protocol's and the adapters'), and of sources.

:class:`DecoderStats` is what ``Decoder.stats`` returns; :class:`~poseaug_stream.stream.sources.base.SourceStats`
extends it with link and command counters, so a counter has one name from the decoder to the
stats JSON.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields

from poseaug_stream.stream.protocol.messages import MsgType

_TYPE_NAMES = {int(t): t.name.lower() for t in MsgType}


@dataclass
class DecoderStats:
    """Counters of a decoder. Byte-level: ``crc_errors`` (a bad CRC, or an adapter's bad
    checksum), ``cobs_errors``, ``length_errors`` (each discarded chunk is also one ``resyncs``,
    its bytes in ``bytes_discarded``; an adapter's bytes skipped while searching for a header are
    ``bytes_discarded`` too). Frame-level: ``version_errors`` (other major, dropped), ``malformed``
    (payload too short for its type or a field out of its schema range; per ``"message.field"``
    in ``malformed_by_field``), ``unknown_type`` (yielded as UnknownFrame), ``incomplete`` (an
    adapter's orientation packet without the acceleration packet it needs). Sequence:
    ``dropped_frames`` over ``seq_gaps``, ``duplicates`` (dropped), ``out_of_order`` (yielded),
    ``seq_wraps``, ``timestamp_wraps``, and over reconnections ``device_restarts`` and
    ``long_gaps`` (see :class:`~.sequence.SequenceTracker`).

    ``frames_seen`` counts every frame-sized thing between delimiters (a non-empty run, or a run
    cut off for being too long; for an adapter, every packet with a header and its full length);
    for our protocol each ends in exactly one of the other outcomes, so always::

        frames_seen == frames + malformed + duplicates + version_errors
                       + crc_errors + cobs_errors + length_errors

    (``frames`` = yielded messages, UnknownFrame included). ``dropped_frames`` is not a term: it
    counts sequence numbers that never arrived intact, which includes those lost to CRC errors.
    """

    bytes_in: int = 0
    frames_seen: int = 0
    frames: int = 0
    frames_by_type: dict[str, int] = field(default_factory=dict)
    crc_errors: int = 0
    cobs_errors: int = 0
    length_errors: int = 0
    resyncs: int = 0
    bytes_discarded: int = 0
    version_errors: int = 0
    malformed: int = 0
    malformed_by_field: dict[str, int] = field(default_factory=dict)
    unknown_type: int = 0
    incomplete: int = 0
    dropped_frames: int = 0
    seq_gaps: int = 0
    duplicates: int = 0
    out_of_order: int = 0
    seq_wraps: int = 0
    timestamp_wraps: int = 0
    device_restarts: int = 0
    long_gaps: int = 0

    def as_dict(self) -> dict:
        return asdict(self)

    def count_type(self, msg_type: int, n: int = 1) -> None:
        name = _TYPE_NAMES.get(msg_type, "unknown")
        self.frames_by_type[name] = self.frames_by_type.get(name, 0) + n

    def count_malformed(self, key: str, n: int = 1) -> None:
        self.malformed += n
        self.malformed_by_field[key] = self.malformed_by_field.get(key, 0) + n

    def add(self, other: DecoderStats) -> None:
        """Add the decoder counters of ``other`` to these (numbers summed, per-key dicts merged);
        fields only a subclass has are left to it."""
        for f in fields(DecoderStats):
            mine, theirs = getattr(self, f.name), getattr(other, f.name)
            if isinstance(mine, dict):
                for k, v in theirs.items():
                    mine[k] = mine.get(k, 0) + v
            else:
                setattr(self, f.name, mine + theirs)

    def decoder_counters(self) -> DecoderStats:
        """A copy of just the decoder counters (what a source adds up over its connections)."""
        out = DecoderStats()
        out.add(self)
        return out
