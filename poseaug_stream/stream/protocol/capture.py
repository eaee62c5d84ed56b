"""Whole-capture paths in numpy: decode a recorded byte stream into arrays, encode arrays into one.

:func:`decode_capture` applies exactly the rules of :class:`~.decoder.StreamDecoder` (same
frames kept, same counters) but processes all frames of equal length at once: delimiters by
``np.flatnonzero``, COBS by lock-step code-chain walking, CRC column by column, records by a
numpy structured view. :func:`encode_imu_raw` is the inverse for IMU samples and is what a mock
device uses to replay an :class:`~poseaug_stream.data.imu_sequence.ImuSequence` (``frame="sensor"``).
Quaternions are wxyz, accelerations sensor-frame specific force in m/s^2, times in microseconds.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from poseaug_stream.errors import InputError
from poseaug_stream.stream.protocol import framing
from poseaug_stream.stream.protocol.messages import (ACC_LSB_PER_M_S2, GYRO_LSB_PER_RAD_S, IMU_DTYPES,
                                                     IMU_FIXED_LEN, IMU_FLAG_HAS_GYRO, IMU_MAX_SENSORS,
                                                     IMU_MIN_SENSORS, QUAT_LSB_PER_UNIT, STATUS_VALID, Frame,
                                                     ImuSample, MalformedFrame, MsgType, UnknownFrame,
                                                     decode_payload, quantize_imu, site_name, sites_to_ids)
from poseaug_stream.stream.protocol.sequence import SequenceTracker
from poseaug_stream.stream.protocol.stats import DecoderStats

log = logging.getLogger(__name__)
_H = framing.HEADER_LEN


@dataclass(eq=False)
class ImuCapture:
    """The IMU samples of a capture as arrays: F frames of N sensors, in stream order.

    Attributes:
        seq: (F,) uint16 sequence numbers. timestamp_us: (F,) uint32 device clock as sent.
        time_us: (F,) int64 device clock unwrapped across u32 wraps (same rule as the stream decoder).
        site_ids: (F, N) uint8. status: (F, N) uint8 status bits.
        quat_wxyz: (F, N, 4) float64 sensor-to-global, wxyz. acc_m_s2: (F, N, 3) sensor-frame
        specific force. gyro_rad_s: (F, N, 3) rad/s (NaN in frames sent without gyro) or None.
        other_frames: every non-IMU frame (device info, status, acks, unknown types) in order.
        stats: the decoder counters. skipped_layout: IMU frames with another sensor count than
        the capture's majority (decoded but not in these arrays).
    """

    seq: np.ndarray
    timestamp_us: np.ndarray
    time_us: np.ndarray
    site_ids: np.ndarray
    status: np.ndarray
    quat_wxyz: np.ndarray
    acc_m_s2: np.ndarray
    gyro_rad_s: np.ndarray | None
    other_frames: list[Frame] = field(default_factory=list)
    stats: DecoderStats = field(default_factory=DecoderStats)
    skipped_layout: int = 0

    @property
    def num_frames(self) -> int:
        return int(self.seq.shape[0])

    @property
    def num_sensors(self) -> int:
        return int(self.site_ids.shape[1])

    @property
    def rate_hz(self) -> float | None:
        """Sample rate from the median spacing of ``time_us`` (None with fewer than 2 frames)."""
        if self.num_frames < 2:
            return None
        step = float(np.median(np.diff(self.time_us)))
        return 1e6 / step if step > 0 else None

    def sample(self, i: int) -> ImuSample:
        """Frame ``i`` as an :class:`ImuSample` (gyro None when that frame carried none)."""
        g = None if self.gyro_rad_s is None or np.isnan(self.gyro_rad_s[i]).any() else self.gyro_rad_s[i]
        return ImuSample(seq=int(self.seq[i]), timestamp_us=int(self.timestamp_us[i]), site_ids=self.site_ids[i],
                         quat_wxyz=self.quat_wxyz[i], acc_m_s2=self.acc_m_s2[i], gyro_rad_s=g,
                         status=self.status[i], time_us=int(self.time_us[i]))

    def to_imu_sequence(self, fps: float | None = None, name: str = "", source: str = ""):
        """An :class:`~poseaug_stream.data.imu_sequence.ImuSequence` with ``frame="sensor"``.

        Orientation matrices come from the (renormalised) quaternions; a zero quaternion (a sensor
        that sent nothing usable) becomes the identity with a logged warning. ``timestamps_s`` are
        the unwrapped device times from the first frame; ``fps`` defaults to :attr:`rate_hz`.
        """
        from poseaug_stream.body.rotations import quat_wxyz_to_matrix
        from poseaug_stream.data.imu_sequence import ImuSequence

        if self.num_frames == 0:
            raise InputError(source or None, "frames", "the capture holds no IMU samples")
        q = self.quat_wxyz.copy()
        zero = np.linalg.norm(q, axis=-1) < 1e-6
        if zero.any():
            log.warning("%d zero quaternions replaced by the identity", int(zero.sum()))
            q[zero] = (1.0, 0.0, 0.0, 0.0)
        rate = fps if fps is not None else (self.rate_hz or 60.0)
        return ImuSequence(ori=quat_wxyz_to_matrix(q), acc_m_s2=self.acc_m_s2, fps=rate, frame="sensor",
                           sites=tuple(site_name(i) for i in self.site_ids[0]), name=name, source=source,
                           gyro_rad_s=self.gyro_rad_s,
                           timestamps_s=(self.time_us - self.time_us[0]) / 1e6)


def _empty_capture(n_sensors: int = 0) -> ImuCapture:
    return ImuCapture(seq=np.zeros(0, np.uint16), timestamp_us=np.zeros(0, np.uint32), time_us=np.zeros(0, np.int64),
                      site_ids=np.zeros((0, n_sensors), np.uint8), status=np.zeros((0, n_sensors), np.uint8),
                      quat_wxyz=np.zeros((0, n_sensors, 4)), acc_m_s2=np.zeros((0, n_sensors, 3)), gyro_rad_s=None)


#: Bytes scanned for delimiters at a time. Bounds the memory of delimiter-dense input: a block
#: needs byte masks and int64 arrays of its runs (up to 8 bytes per 2 input bytes each), ~15 MB
#: for 1 MiB whatever the file size.
BLOCK_BYTES = 1 << 20
#: Candidate frames (runs of a possible frame length) decoded together. The vectorised work is
#: per frame length, so fewer, larger batches are faster; 65536 frames of <= 255 bytes keep a
#: batch's row copies (COBS, CRC, records: ~5 per byte) near 80 MB at worst.
BATCH_FRAMES = 1 << 16


def _track_sequence(seq: np.ndarray, ts: np.ndarray, stats: DecoderStats,
                    tracker: SequenceTracker) -> tuple[np.ndarray, np.ndarray]:
    """Keep mask and unwrapped times for frames in arrival order (the SequenceTracker rules),
    continuing from ``tracker``'s state and leaving it at the last frame."""
    n = len(seq)
    keep = np.zeros(n, bool)
    time = np.zeros(n, np.int64)
    if n == 0:
        return keep, time
    s_all, t_all = seq.astype(np.int64), ts.astype(np.int64)
    i0 = 0
    if tracker.last_seq is None:  # the first frame of the stream is in order by definition
        time[0] = tracker.step(int(s_all[0]), int(t_all[0]), stats)
        keep[0] = True
        i0 = 1
    s = np.concatenate([[tracker.last_seq], s_all[i0:]])
    t = np.concatenate([[tracker.last_ts], t_all[i0:]])
    d = (s[1:] - s[:-1] - 1) & 0xFFFF
    if (d < 0x8000).all():
        # Common case: no duplicate and no late frame, so "last" is always the previous frame.
        stats.seq_gaps += int((d > 0).sum())
        stats.dropped_frames += int(d.sum())
        stats.seq_wraps += int((s[1:] < s[:-1]).sum())
        dt = ((t[1:] - t[:-1] + 0x80000000) & 0xFFFFFFFF) - 0x80000000
        stats.timestamp_wraps += int(((dt > 0) & (t[1:] < t[:-1])).sum())
        time[i0:] = tracker.time_us + np.cumsum(dt)
        keep[i0:] = True
        if n > i0:
            tracker.last_seq, tracker.last_ts, tracker.time_us = int(s[-1]), int(t[-1]), int(time[-1])
        return keep, time
    for i in range(i0, n):
        t_us = tracker.step(int(s_all[i]), int(t_all[i]), stats)
        if t_us is not None:
            keep[i], time[i] = True, t_us
    return keep, time


@dataclass
class _ImuPart:
    """The valid IMU frames of N sensors of one batch, in stream order (wire integers)."""

    seq: np.ndarray
    ts: np.ndarray
    time_us: np.ndarray
    site: np.ndarray
    status: np.ndarray
    quat: np.ndarray
    acc: np.ndarray
    gyro: np.ndarray  # (F, N, 3) int16, zero where has_gyro is False
    has_gyro: np.ndarray


def _runs(block: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Starts and lengths of the non-empty runs between 0x00 bytes of a block that ends with one."""
    nz = block != 0
    if not nz.any():
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    edge = np.diff(nz.view(np.int8), prepend=np.int8(0))  # +1 where a run starts, -1 after it ends
    starts = np.flatnonzero(edge == 1)
    ends = np.flatnonzero(edge == -1)
    return starts, ends - starts


def _imu_checks(dec: np.ndarray, r: np.ndarray, stats: DecoderStats) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sensor counts, gyro flags and validity of the IMU rows ``r`` of one length group, counting
    the malformed ones by reason with the checks (and order) of :func:`~.messages.decode_payload`."""
    payload_len = dec.shape[1] - _H - framing.CRC_LEN
    cnt = dec[r, _H].astype(np.int64)  # rows are >= 10 bytes, so these two columns exist
    gy = (dec[r, _H + 1] & IMU_FLAG_HAS_GYRO) != 0
    rec = np.where(gy, IMU_DTYPES[True].itemsize, IMU_DTYPES[False].itemsize)
    short = np.full(len(r), payload_len < IMU_FIXED_LEN)
    bad_count = ~short & ((cnt < IMU_MIN_SENSORS) | (cnt > IMU_MAX_SENSORS))
    truncated = ~short & ~bad_count & (payload_len < IMU_FIXED_LEN + cnt * rec)
    if (short | truncated).any():
        stats.count_malformed("imu_sample.length", int((short | truncated).sum()))
    if bad_count.any():
        stats.count_malformed("imu_sample.sensor_count", int(bad_count.sum()))
    return cnt, gy, ~(short | bad_count | truncated)


def _scan_block(block: np.ndarray, offset: int, stats: DecoderStats) -> tuple[np.ndarray, np.ndarray]:
    """Count the chunks of one block of whole delimited chunks (it ends with 0x00) and their
    length errors; returns absolute starts and lengths of the chunks of a possible frame length."""
    starts, lengths = _runs(block)
    stats.frames_seen += int(starts.size)
    bad_len = (lengths <= framing.MIN_FRAME_LEN) | (lengths > framing.MAX_ENCODED_LEN)
    stats.length_errors += int(bad_len.sum())
    stats.resyncs += int(bad_len.sum())
    stats.bytes_discarded += int(lengths[bad_len].sum())
    return starts[~bad_len] + offset, lengths[~bad_len]


def _decode_batch(buf: np.ndarray, starts: np.ndarray, lengths: np.ndarray, stats: DecoderStats,
                  tracker: SequenceTracker, parts: dict[int, list[_ImuPart]], other: list[Frame]) -> None:
    """Decode candidate chunks (in stream order, 11..255 bytes) into ``parts`` and ``other``."""
    # Per length group: COBS, CRC, version. Keep (chunk index, group, row) of the good frames.
    good_chunk, good_group, good_row = [], [], []
    groups: list[np.ndarray] = []
    for e in np.unique(lengths).tolist():
        idx = np.flatnonzero(lengths == e)
        # rows of e bytes starting at each chunk: a strided view, only the selected rows are copied
        dec, ok = framing.cobs_decode_rows(sliding_window_view(buf, e)[starts[idx]])
        stats.cobs_errors += int((~ok).sum())
        crc = framing.crc16_rows(np.ascontiguousarray(dec[:, :-2].T).T)
        sent = dec[:, -2].astype(np.uint16) | (dec[:, -1].astype(np.uint16) << 8)
        crc_bad = ok & (crc != sent)
        stats.crc_errors += int(crc_bad.sum())
        bad = ~ok | crc_bad
        stats.resyncs += int(bad.sum())
        stats.bytes_discarded += int(bad.sum()) * e
        version_bad = ~bad & ((dec[:, 0] >> 4) != framing.VERSION_BYTE >> 4)
        stats.version_errors += int(version_bad.sum())
        good = ~bad & ~version_bad
        g = len(groups)
        groups.append(dec)
        good_chunk.append(idx[good])
        good_group.append(np.full(int(good.sum()), g, np.int64))
        good_row.append(np.flatnonzero(good))
    if not groups:
        return
    order = np.argsort(np.concatenate(good_chunk), kind="stable")
    grp = np.concatenate(good_group)[order]
    row = np.concatenate(good_row)[order]
    n = len(order)
    version = np.empty(n, np.uint8)
    mtype = np.empty(n, np.uint8)
    seq = np.empty(n, np.uint16)
    ts = np.empty(n, np.uint32)
    for g, dec in enumerate(groups):
        sel = grp == g
        r = row[sel]
        version[sel], mtype[sel] = dec[r, 0], dec[r, 1]
        seq[sel] = dec[r, 2].astype(np.uint16) | (dec[r, 3].astype(np.uint16) << 8)
        ts[sel] = (dec[r, 4].astype(np.uint32) | (dec[r, 5].astype(np.uint32) << 8)
                   | (dec[r, 6].astype(np.uint32) << 16) | (dec[r, 7].astype(np.uint32) << 24))
    keep, time_us = _track_sequence(seq, ts, stats, tracker)

    # IMU frames, vectorised per (group, sensor count, gyro flag); the rest one by one.
    is_imu = keep & (mtype == MsgType.IMU_SAMPLE)
    imu_pos = np.flatnonzero(is_imu)
    n_sens = np.full(n, -1, np.int64)
    has_gyro = np.zeros(n, bool)
    valid_imu = np.zeros(n, bool)
    for g, dec in enumerate(groups):
        sel = imu_pos[grp[imu_pos] == g]
        if sel.size:
            n_sens[sel], has_gyro[sel], valid_imu[sel] = _imu_checks(dec, row[sel], stats)
    yielded = valid_imu.copy()
    for i in np.flatnonzero(keep & (mtype != MsgType.IMU_SAMPLE)).tolist():
        raw = groups[grp[i]][row[i]]
        msg = decode_payload(int(version[i]), int(mtype[i]), int(seq[i]), int(ts[i]),
                             raw[_H:len(raw) - framing.CRC_LEN].tobytes())
        if isinstance(msg, MalformedFrame):
            stats.count_malformed(msg.key)
            continue
        if isinstance(msg, UnknownFrame):
            stats.unknown_type += 1
        object.__setattr__(msg, "time_us", int(time_us[i]))
        other.append(msg)
        yielded[i] = True
    stats.frames += int(yielded.sum())
    for t, c in zip(*np.unique(mtype[yielded], return_counts=True)):
        stats.count_type(int(t), int(c))

    imu_idx = np.flatnonzero(valid_imu)
    for ns in np.unique(n_sens[imu_idx]).tolist():
        chosen = imu_idx[n_sens[imu_idx] == ns]
        f = chosen.size
        site = np.zeros((f, ns), np.uint8)
        status = np.zeros((f, ns), np.uint8)
        quat = np.zeros((f, ns, 4), np.int16)
        acc = np.zeros((f, ns, 3), np.int16)
        gyro = np.zeros((f, ns, 3), np.int16)
        for g, dec in enumerate(groups):
            for gy in (False, True):
                m = (grp[chosen] == g) & (has_gyro[chosen] == gy)
                if not m.any():
                    continue
                dt = IMU_DTYPES[gy]
                body = dec[row[chosen[m]], _H + IMU_FIXED_LEN:_H + IMU_FIXED_LEN + ns * dt.itemsize]
                rec = np.ascontiguousarray(body).view(dt).reshape(-1, ns)
                site[m], status[m], quat[m], acc[m] = rec["site_id"], rec["status"], rec["quat_wxyz"], rec["acc_m_s2"]
                if gy:
                    gyro[m] = rec["gyro_rad_s"]
        parts.setdefault(ns, []).append(_ImuPart(seq[chosen], ts[chosen], time_us[chosen], site, status, quat, acc,
                                                 gyro, has_gyro[chosen]))


def decode_capture(data: bytes | bytearray | memoryview | np.ndarray, block_bytes: int = BLOCK_BYTES,
                   batch_frames: int = BATCH_FRAMES) -> ImuCapture:
    """Decode a whole recorded byte stream at once -> :class:`ImuCapture`. Never raises on content.

    Same frames and counters as feeding ``data`` to a fresh StreamDecoder in one call; a trailing
    partial frame (no delimiter) is ignored unless it is longer than any frame (a length error).
    The stream is scanned in blocks of about ``block_bytes`` cut at delimiters and its candidate
    frames decoded in batches of about ``batch_frames`` (the sequence state carries over), so
    memory beyond the input and the result stays bounded whatever the input holds (50 MB of 0x00
    bytes once took 29x the file; see tests/stream/test_protocol_memory.py for the budget).
    """
    raw = data.astype(np.uint8).tobytes() if isinstance(data, np.ndarray) else bytes(data)
    buf = np.frombuffer(raw, np.uint8)
    stats = DecoderStats(bytes_in=len(raw))
    end = raw.rfind(b"\x00") + 1  # everything after the last delimiter is the tail
    tail = len(raw) - end
    tracker = SequenceTracker()
    parts: dict[int, list[_ImuPart]] = {}
    other: list[Frame] = []
    pending: list[tuple[np.ndarray, np.ndarray]] = []
    n_pending = 0

    def flush() -> None:
        nonlocal n_pending
        if n_pending:
            _decode_batch(buf, np.concatenate([p[0] for p in pending]), np.concatenate([p[1] for p in pending]),
                          stats, tracker, parts, other)
        pending.clear()
        n_pending = 0

    pos = 0
    while pos < end:
        stop = min(pos + max(1, int(block_bytes)), end)
        if stop < end:
            cut = raw.rfind(b"\x00", pos, stop)
            stop = (cut if cut >= 0 else raw.find(b"\x00", stop)) + 1  # a run longer than a block: to its end
        cand = _scan_block(buf[pos:stop], pos, stats)
        pending.append(cand)
        n_pending += cand[0].size
        if n_pending >= batch_frames:
            flush()
        pos = stop
    flush()
    if tail > framing.MAX_ENCODED_LEN:
        stats.frames_seen += 1
        stats.length_errors += 1
        stats.resyncs += 1
        stats.bytes_discarded += tail
    if not parts:
        cap = _empty_capture()
        cap.other_frames, cap.stats = other, stats
        return cap
    totals = {ns: sum(p.seq.size for p in ps) for ns, ps in parts.items()}
    n_major = max(totals, key=lambda ns: (totals[ns], -ns))  # the most common count, the smallest on a tie
    skipped = sum(totals.values()) - totals[n_major]
    if skipped:
        log.debug("%d IMU frames with another sensor count than %d skipped", skipped, n_major)
    chosen = parts[n_major]

    def cat(name: str) -> np.ndarray:
        return np.concatenate([getattr(p, name) for p in chosen])

    has_gyro = cat("has_gyro")
    gyro = None
    if has_gyro.any():
        gyro = np.where(has_gyro[:, None, None], cat("gyro") / float(GYRO_LSB_PER_RAD_S), np.nan)
    return ImuCapture(seq=cat("seq"), timestamp_us=cat("ts"), time_us=cat("time_us"), site_ids=cat("site"),
                      status=cat("status"), quat_wxyz=cat("quat") / float(QUAT_LSB_PER_UNIT),
                      acc_m_s2=cat("acc") / float(ACC_LSB_PER_M_S2), gyro_rad_s=gyro, other_frames=other,
                      stats=stats, skipped_layout=skipped)


def encode_imu_raw(seq: np.ndarray, timestamp_us: np.ndarray, site_ids: np.ndarray, status: np.ndarray,
                   quat_q14: np.ndarray, acc_raw: np.ndarray, gyro_raw: np.ndarray | None) -> bytes:
    """Wire bytes of F imu_sample frames from wire integers, all at once.

    Shapes: seq (F,), timestamp_us (F,) (both wrap), site_ids (N,) or (F, N), status (F, N),
    quat_q14 (F, N, 4), acc_raw (F, N, 3), gyro_raw (F, N, 3) or None. Byte-identical to
    encoding each frame with :func:`~.messages.encode_message` or the C ``pa_encode_imu_sample``.
    """
    quat_q14 = np.asarray(quat_q14, np.int16)
    f, n = quat_q14.shape[:2]
    if not IMU_MIN_SENSORS <= n <= IMU_MAX_SENSORS:
        raise InputError(None, "site_ids", f"need {IMU_MIN_SENSORS}..{IMU_MAX_SENSORS} sensors, got {n}")
    has_gyro = gyro_raw is not None
    dt = IMU_DTYPES[has_gyro]
    rec = np.zeros((f, n), dtype=dt)
    rec["site_id"] = np.broadcast_to(np.asarray(site_ids, np.uint8), (f, n))
    rec["status"] = status
    rec["quat_wxyz"], rec["acc_m_s2"] = quat_q14, acc_raw
    if has_gyro:
        rec["gyro_rad_s"] = gyro_raw
    length = _H + IMU_FIXED_LEN + n * dt.itemsize + framing.CRC_LEN
    raw = np.zeros((f, length), np.uint8)
    raw[:, 0] = framing.VERSION_BYTE
    raw[:, 1] = MsgType.IMU_SAMPLE
    raw[:, 2:4] = (np.asarray(seq).astype(np.int64) & 0xFFFF).astype("<u2").view(np.uint8).reshape(f, 2)
    raw[:, 4:8] = (np.asarray(timestamp_us).astype(np.int64) & 0xFFFFFFFF).astype("<u4").view(np.uint8).reshape(f, 4)
    raw[:, _H] = n
    raw[:, _H + 1] = IMU_FLAG_HAS_GYRO if has_gyro else 0
    raw[:, _H + IMU_FIXED_LEN:length - 2] = rec.view(np.uint8).reshape(f, -1)
    crc = framing.crc16_rows(np.ascontiguousarray(raw[:, :-2].T).T)
    raw[:, -2] = (crc & 0xFF).astype(np.uint8)
    raw[:, -1] = (crc >> 8).astype(np.uint8)
    return framing.cobs_encode_rows(raw).tobytes()


def encode_imu_arrays(seq: np.ndarray, timestamp_us: np.ndarray, site_ids: np.ndarray, quat_wxyz: np.ndarray,
                      acc_m_s2: np.ndarray, gyro_rad_s: np.ndarray | None = None,
                      status: np.ndarray | None = None) -> bytes:
    """Float arrays -> wire bytes: quat_wxyz (F, N, 4), acc_m_s2 (F, N, 3) sensor-frame specific
    force, gyro_rad_s (F, N, 3) or None, status (F, N) (default VALID; clipping bits are added)."""
    quat_wxyz = np.asarray(quat_wxyz, np.float64)
    f, n = quat_wxyz.shape[:2]
    for name, arr, w in (("quat_wxyz", quat_wxyz, 4), ("acc_m_s2", acc_m_s2, 3), ("gyro_rad_s", gyro_rad_s, 3)):
        if arr is not None and (np.shape(arr) != (f, n, w) or not np.isfinite(arr).all()):
            raise InputError(None, name, f"must be finite with shape ({f}, {n}, {w}), got {np.shape(arr)}")
    st = np.full((f, n), STATUS_VALID, np.uint8) if status is None else np.asarray(status, np.uint8)
    q, a, g, st = quantize_imu(quat_wxyz, acc_m_s2, gyro_rad_s, st)
    return encode_imu_raw(seq, timestamp_us, site_ids, st, q, a, g)


def _sequence_arrays(imu, site_ids: np.ndarray | None, start_timestamp_us: int):
    from poseaug_stream.body.rotations import matrix_to_quat_wxyz

    src = imu.name or "ImuSequence"
    if imu.frame != "sensor":
        raise InputError(src, "frame", "the wire carries sensor-frame specific force; "
                                       "convert the sequence to frame='sensor' first")
    if site_ids is None:
        if not imu.sites:
            raise InputError(src, "sites", "no site names: pass site_ids")
        site_ids = sites_to_ids(imu.sites, src)
    if imu.timestamps_s is not None:
        rel = np.rint((imu.timestamps_s - imu.timestamps_s[0]) * 1e6).astype(np.int64)
    else:
        rel = np.rint(np.arange(imu.num_frames) * 1e6 / imu.fps).astype(np.int64)
    return matrix_to_quat_wxyz(imu.ori), np.asarray(site_ids, np.uint8), (rel + start_timestamp_us) & 0xFFFFFFFF


def encode_imu_sequence(imu, start_seq: int = 0, start_timestamp_us: int = 0,
                        site_ids: np.ndarray | None = None) -> bytes:
    """Wire bytes of every frame of an ImuSequence (``frame="sensor"``), seq and clock from the starts.

    Site ids come from ``imu.sites`` (names of the site table) unless given; timestamps from
    ``imu.timestamps_s`` or ``index / fps``.
    """
    quat, sites, ts = _sequence_arrays(imu, site_ids, start_timestamp_us)
    seq = (start_seq + np.arange(imu.num_frames)) & 0xFFFF
    return encode_imu_arrays(seq, ts, sites, quat, imu.acc_m_s2, imu.gyro_rad_s)


def imu_sample_from_sequence(imu, index: int, seq: int, timestamp_us: int,
                             site_ids: np.ndarray | None = None) -> ImuSample:
    """Frame ``index`` of an ImuSequence (``frame="sensor"``) as an :class:`ImuSample` to encode."""
    part = imu.slice(index, index + 1)
    quat, sites, _ = _sequence_arrays(part, site_ids, 0)
    return ImuSample(seq=seq & 0xFFFF, timestamp_us=timestamp_us & 0xFFFFFFFF, site_ids=sites, quat_wxyz=quat[0],
                     acc_m_s2=part.acc_m_s2[0], gyro_rad_s=None if part.gyro_rad_s is None else part.gyro_rad_s[0])


def encode_imu_sequence_frame(imu, index: int, seq: int, timestamp_us: int,
                              site_ids: np.ndarray | None = None) -> bytes:
    """Wire bytes of frame ``index`` of an ImuSequence (``frame="sensor"``): what a mock device
    sends per tick. Byte-identical to the same frame of :func:`encode_imu_sequence`."""
    from poseaug_stream.stream.protocol.messages import encode_message

    return encode_message(imu_sample_from_sequence(imu, index, seq, timestamp_us, site_ids))
