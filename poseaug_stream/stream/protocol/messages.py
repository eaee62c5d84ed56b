"""Typed protocol messages and their payload codec, driven by the generated :mod:`.layout` tables.

Conventions at this boundary: quaternions are **wxyz** (scalar first), sensor-to-global;
``acc_m_s2`` is specific force in the sensor frame (gravity included, a sensor at rest reads
+9.81 m/s^2 along its up axis); ``gyro_rad_s`` is angular velocity in the sensor frame;
times are device microseconds. On the wire these are int16 fixed point with the scales of
:data:`QUAT_LSB_PER_UNIT`, :data:`ACC_LSB_PER_M_S2` and :data:`GYRO_LSB_PER_RAD_S`; encoding
rounds to nearest (ties to even) and saturates, setting the ``*_clipped`` status bits.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from enum import IntEnum
from typing import ClassVar, Union

import numpy as np

from poseaug_stream.errors import InputError, PoseaugError
from poseaug_stream.stream.protocol import framing, layout

QUAT_LSB_PER_UNIT: int = layout.QUAT_LSB_PER_UNIT
ACC_LSB_PER_M_S2: int = layout.ACC_LSB_PER_M_S2
GYRO_LSB_PER_RAD_S: int = layout.GYRO_LSB_PER_RAD_S
MAX_SENSORS: int = layout.MAX_SENSORS

MsgType = IntEnum("MsgType", {name.upper(): spec["id"] for name, spec in layout.MESSAGES.items()})
MsgType.__doc__ = "Message type ids of the schema (``MsgType.IMU_SAMPLE`` = 0x01, ...)."
AckResult = IntEnum("AckResult", {name.upper(): v for name, v in layout.ACK_RESULTS.items()})
AckResult.__doc__ = "The result byte of an ack."
COMMAND_TYPES: frozenset[int] = frozenset(
    spec["id"] for spec in layout.MESSAGES.values() if spec["direction"] == "host_to_device")


#: The C library's return codes, generated from schema.toml [status_codes] with the PA_* defines.
CStatus = layout.CStatus

SITE_NAMES: dict[int, str] = dict(layout.SITES)
SITE_IDS: dict[str, int] = {name: i for i, name in SITE_NAMES.items()}
SITE_UNASSIGNED: int = SITE_IDS["unassigned"]
#: The six body sites in wire-id order 0..5.
SENSOR_SITES: tuple[str, ...] = tuple(SITE_NAMES[i] for i in sorted(SITE_NAMES) if i != SITE_UNASSIGNED)


def _bit(name: str) -> int:
    first, width = layout.STATUS_BITS[name]
    return ((1 << width) - 1) << first


STATUS_VALID = _bit("valid")
STATUS_STALE = _bit("stale")
STATUS_ACC_CLIPPED = _bit("acc_clipped")
STATUS_GYRO_CLIPPED = _bit("gyro_clipped")
STATUS_ACCURACY_MASK = _bit("accuracy")
STATUS_ACCURACY_SHIFT = layout.STATUS_BITS["accuracy"][0]
STATUS_MAG_DISTURBED = _bit("mag_disturbed")
IMU_FLAG_HAS_GYRO = 1 << layout.IMU_FLAGS["has_gyro"]
DEVICE_FLAG_HAS_GYRO = 1 << layout.DEVICE_FLAGS["has_gyro"]
DEVICE_FLAG_STREAMING = 1 << layout.DEVICE_FLAGS["streaming"]
STATUS_FLAG_STREAMING = 1 << layout.STATUS_FLAGS["streaming"]


class FrameError(PoseaugError):
    """A single frame given to :func:`parse_frame` is unusable; ``kind`` names the check."""

    def __init__(self, kind: str, reason: str):
        self.kind = kind
        super().__init__(f"{kind}: {reason}")


def site_name(site_id: int) -> str:
    """Name of a wire site id (``"site_<id>"`` for reserved ids)."""
    return SITE_NAMES.get(int(site_id), f"site_{int(site_id)}")


def site_id_of(name: str) -> int | None:
    """The wire id of a site name, the inverse of :func:`site_name` (``"site_7"`` -> 7); None if neither."""
    if name in SITE_IDS:
        return SITE_IDS[name]
    if name.startswith("site_") and name[5:].isdigit() and int(name[5:]) < 256:
        return int(name[5:])
    return None


def sites_to_ids(sites: tuple[str, ...] | list[str], source: str | None = None) -> np.ndarray:
    """``(S,)`` site names -> ``(S,)`` uint8 wire ids; raises :class:`InputError` on unknown names."""
    unknown = [s for s in sites if s not in SITE_IDS]
    if unknown:
        raise InputError(source, "sites", f"unknown site names {unknown}; known: {list(SITE_IDS)}")
    return np.array([SITE_IDS[s] for s in sites], dtype=np.uint8)


# --------------------------------------------------------------------------------------- messages


@dataclass(eq=False)
class ImuSample:
    """One sample of N sensors, taken at device time ``timestamp_us``.

    Attributes:
        seq: frame sequence number (u16, wraps).
        timestamp_us: device clock in microseconds as sent (u32, wraps every 71.6 min).
        site_ids: (N,) uint8 wire site ids (``SITE_NAMES``).
        quat_wxyz: (N, 4) float64 sensor-to-global orientation, wxyz, unit norm up to Q14 rounding.
        acc_m_s2: (N, 3) float64 specific force in the sensor frame (gravity included), m/s^2.
        gyro_rad_s: (N, 3) float64 angular velocity in the sensor frame, rad/s, or None.
        status: (N,) uint8 per-sensor status bits (``STATUS_*``); None encodes as ``STATUS_VALID``.
        time_us: timestamp unwrapped by the decoder (int, monotonic across u32 wraps), else None.
    """

    seq: int
    timestamp_us: int
    site_ids: np.ndarray
    quat_wxyz: np.ndarray
    acc_m_s2: np.ndarray
    gyro_rad_s: np.ndarray | None = None
    status: np.ndarray | None = None
    time_us: int | None = None
    msg_type: ClassVar[int] = MsgType.IMU_SAMPLE

    @property
    def num_sensors(self) -> int:
        return int(len(self.site_ids))


@dataclass(frozen=True)
class DeviceInfo:
    """What the device is: firmware version, sensor sites, rate and ranges.

    ``protocol_minor`` comes from the frame header (the protocol version byte is the header's).
    ``site_ids`` are in sample order; ``sensor_count`` is their number.
    """

    seq: int
    timestamp_us: int
    fw_major: int
    fw_minor: int
    fw_patch: int
    sample_rate_hz: int
    max_rate_hz: int
    acc_range_g: int
    flags: int
    gyro_range_dps: int
    device_id: int
    site_ids: tuple[int, ...]
    protocol_minor: int = layout.VERSION_MINOR
    time_us: int | None = field(default=None, compare=False)
    msg_type: ClassVar[int] = MsgType.DEVICE_INFO

    @property
    def sensor_count(self) -> int:
        return len(self.site_ids)

    @property
    def sites(self) -> tuple[str, ...]:
        return tuple(site_name(i) for i in self.site_ids)

    @property
    def has_gyro(self) -> bool:
        return bool(self.flags & DEVICE_FLAG_HAS_GYRO)


@dataclass(frozen=True)
class Status:
    """Heartbeat: battery (mV, %, 255 = unknown) and saturating error counters of the device."""

    seq: int
    timestamp_us: int
    battery_mv: int
    battery_pct: int
    flags: int
    uptime_s: int
    i2c_errors: int
    sensor_resets: int
    tx_dropped: int
    rx_crc_errors: int
    rx_framing_errors: int
    time_us: int | None = field(default=None, compare=False)
    msg_type: ClassVar[int] = MsgType.STATUS


@dataclass(frozen=True)
class Ack:
    """The device's answer to the command frame ``acked_seq`` of type ``acked_type``."""

    seq: int
    timestamp_us: int
    acked_type: int
    result: int
    acked_seq: int
    time_us: int | None = field(default=None, compare=False)
    msg_type: ClassVar[int] = MsgType.ACK


@dataclass(frozen=True)
class Command:
    """A host -> device command: ``kind`` is one of the ``MsgType.CMD_*`` values.

    ``rate_hz`` is used by ``CMD_SET_RATE``, ``duration_ms`` by ``CMD_IDENTIFY``.
    """

    seq: int
    timestamp_us: int
    kind: int
    rate_hz: int = 0
    duration_ms: int = 0
    time_us: int | None = field(default=None, compare=False)

    @property
    def msg_type(self) -> int:
        return int(self.kind)


@dataclass(frozen=True)
class UnknownFrame:
    """A CRC-valid frame of a message type this host does not know (a newer minor version)."""

    seq: int
    timestamp_us: int
    msg_type: int
    version: int
    payload: bytes
    time_us: int | None = field(default=None, compare=False)


Frame = Union[ImuSample, DeviceInfo, Status, Ack, Command, UnknownFrame]


@dataclass(frozen=True)
class MalformedFrame:
    """A CRC-valid frame whose payload breaks its type's v1 layout: too short (``bad_field ==
    "length"``) or a field outside its schema range (``bad_field`` names it, e.g. ``"sample_rate_hz"``).

    Not a message: decoders count it (``malformed``) and drop it. Its seq is real (the CRC holds),
    so a decoder asked to (``StreamDecoder(yield_malformed=True)``) hands it on for sequence
    accounting across connections; ``reason`` is a one-line description for logs.
    """

    seq: int
    timestamp_us: int
    msg_type: int
    bad_field: str
    reason: str
    time_us: int | None = field(default=None, compare=False)

    @property
    def key(self) -> str:
        """``"<message name>.<field>"``, the key of ``DecoderStats.malformed_by_field``."""
        return f"{message_name(self.msg_type)}.{self.bad_field}"


def message_name(msg_type: int) -> str:
    """Schema name of a message type id (``"type_0x7f"`` for ids the schema does not define)."""
    for name, spec in layout.MESSAGES.items():
        if spec["id"] == msg_type:
            return name
    return f"type_0x{int(msg_type):02x}"

_FMT = {"u8": "B", "i8": "b", "u16": "H", "i16": "h", "u32": "I", "i32": "i"}
_NP = {"u8": "u1", "i8": "i1", "u16": "<u2", "i16": "<i2", "u32": "<u4", "i32": "<i4"}


class _Codec:
    """Pack/unpack of one message's fields as listed in the schema: scalars and fixed arrays,
    then at most one variable array whose length is a previous field, with the schema's ranges."""

    def __init__(self, spec: dict):
        self.fields = spec["fields"]
        self.ranges = spec.get("ranges", {})
        self.var = next(((n, t, c) for n, t, c, _ in self.fields if isinstance(c, str)), None)
        fixed = [(n, t, c) for n, t, c, _ in self.fields if not isinstance(c, str)]
        self.fixed = fixed
        self.struct = struct.Struct("<" + "".join(f"{c or ''}{_FMT[t]}" for _, t, c in fixed))
        self.count_fields = {c for _, _, c, _ in self.fields if isinstance(c, str)}

    def unpack(self, payload: bytes) -> dict | tuple[str, str]:
        """The field values, or ``(field, reason)`` when the payload is malformed (``"length"``
        when too short; a ranged field's name when out of range, checked in schema order)."""
        if len(payload) < self.struct.size:
            return "length", f"payload of {len(payload)} bytes, the v1 layout needs {self.struct.size}"
        flat = self.struct.unpack_from(payload, 0)
        out, i = {}, 0
        for name, _, count in self.fixed:
            if count:
                out[name], i = tuple(flat[i:i + count]), i + count
            else:
                out[name], i = flat[i], i + 1
        bad = range_problem(self.ranges, out)
        if bad is not None:
            return bad
        if self.var:
            name, t, cfield = self.var
            n = out[cfield]
            size = struct.calcsize(_FMT[t])
            if n > MAX_SENSORS:  # only reachable for a count field the schema gives no range
                return cfield, f"{cfield} {n} exceeds {MAX_SENSORS}"
            if len(payload) < self.struct.size + n * size:
                return "length", f"payload of {len(payload)} bytes, {n} {name} need {self.struct.size + n * size}"
            out[name] = struct.unpack_from(f"<{n}{_FMT[t]}", payload, self.struct.size)
        return out

    def pack(self, values: dict) -> bytes:
        if self.var:
            var_name, var_type, cfield = self.var
            values = {**values, cfield: len(values[var_name])}
        flat: list[int] = []
        for name, _, count in self.fixed:
            flat.extend(values[name] if count else [values[name]])
        out = self.struct.pack(*flat)
        if self.var:
            out += struct.pack(f"<{len(values[var_name])}{_FMT[var_type]}", *values[var_name])
        return out


def range_problem(ranges: dict, values: dict) -> tuple[str, str] | None:
    """``(field, reason)`` of the first field of ``values`` outside its schema range, else None.

    ``ranges`` maps a field to ``(lo, hi)``; a str bound is the value of that other field. Fields
    with constant bounds are checked first, so a reason never cites an out-of-range bound."""
    for name, (lo, hi) in sorted(ranges.items(), key=lambda kv: any(isinstance(b, str) for b in kv[1])):
        v = values[name]
        lo_v = values[lo] if isinstance(lo, str) else lo
        hi_v = values[hi] if isinstance(hi, str) else hi
        if not lo_v <= v <= hi_v:
            span = f"{lo_v}..{hi_v}" + (f" ({hi})" if isinstance(hi, str) else "")
            return name, f"{name} {v} outside {span}"
    return None


_CODECS = {spec["id"]: _Codec(spec) for spec in layout.MESSAGES.values()}
_IMU = layout.MESSAGES["imu_sample"]
_REP = _IMU["repeat"]
IMU_FIXED_LEN: int = _IMU["fixed_len"]
IMU_RECORD_LEN: int = _REP["base_len"]
IMU_RECORD_GYRO_LEN: int = _REP["base_len"] + _REP["opt_len"]
#: imu_sample sensor_count bounds (schema range): a sample of 0 sensors is malformed.
IMU_MIN_SENSORS, IMU_MAX_SENSORS = _IMU["ranges"]["sensor_count"]


def imu_record_dtype(has_gyro: bool) -> np.dtype:
    """The packed numpy dtype of one sensor record of an imu_sample (16 or 22 bytes)."""
    fields = list(_REP["fields"]) + (list(_REP["optional"]) if has_gyro else [])
    dt = np.dtype([(n, _NP[t], (c,)) if c else (n, _NP[t]) for n, t, c, _ in fields])
    if dt.itemsize != (IMU_RECORD_GYRO_LEN if has_gyro else IMU_RECORD_LEN):
        raise RuntimeError("layout.py is inconsistent: regenerate it with firmware_protocol/tools/gen_protocol.py")
    return dt


IMU_DTYPES = {False: imu_record_dtype(False), True: imu_record_dtype(True)}


def quantize(values: np.ndarray, lsb_per_unit: int) -> tuple[np.ndarray, np.ndarray]:
    """(...) floats -> ((...) int16 = rint(values * lsb_per_unit) saturated, (...) bool clipped)."""
    scaled = np.rint(np.asarray(values, dtype=np.float64) * lsb_per_unit)
    clipped = (scaled > 32767) | (scaled < -32768)
    return np.clip(scaled, -32768, 32767).astype(np.int16), clipped


def imu_payload_raw(site_ids: np.ndarray, status: np.ndarray, quat_q14: np.ndarray, acc_raw: np.ndarray,
                    gyro_raw: np.ndarray | None) -> bytes:
    """imu_sample payload from wire integers: (N,) site ids, (N,) status, (N, 4), (N, 3), (N, 3)|None."""
    has_gyro = gyro_raw is not None
    rec = np.zeros(len(site_ids), dtype=IMU_DTYPES[has_gyro])
    rec["site_id"], rec["status"] = site_ids, status
    rec["quat_wxyz"], rec["acc_m_s2"] = quat_q14, acc_raw
    if has_gyro:
        rec["gyro_rad_s"] = gyro_raw
    return bytes([len(site_ids), IMU_FLAG_HAS_GYRO if has_gyro else 0]) + rec.tobytes()


def quantize_imu(quat_wxyz: np.ndarray, acc_m_s2: np.ndarray, gyro_rad_s: np.ndarray | None,
                 status: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray]:
    """Float sample arrays (..., N, 4/3/3) -> wire integers, with clipping recorded in ``status``."""
    q, _ = quantize(quat_wxyz, QUAT_LSB_PER_UNIT)
    a, a_clip = quantize(acc_m_s2, ACC_LSB_PER_M_S2)
    status = np.asarray(status, dtype=np.uint8) | np.where(a_clip.any(-1), STATUS_ACC_CLIPPED, 0).astype(np.uint8)
    g = None
    if gyro_rad_s is not None:
        g, g_clip = quantize(gyro_rad_s, GYRO_LSB_PER_RAD_S)
        status = status | np.where(g_clip.any(-1), STATUS_GYRO_CLIPPED, 0).astype(np.uint8)
    return q, a, g, status


def _check_imu(s: ImuSample) -> None:
    n = len(s.site_ids)
    if not IMU_MIN_SENSORS <= n <= IMU_MAX_SENSORS:
        raise InputError(None, "site_ids", f"need 1..{MAX_SENSORS} sensors, got {n}")
    arrays = (("quat_wxyz", s.quat_wxyz, 4), ("acc_m_s2", s.acc_m_s2, 3), ("gyro_rad_s", s.gyro_rad_s, 3))
    for name, arr, width in arrays:
        if arr is None:
            continue
        arr = np.asarray(arr)
        if arr.shape != (n, width):
            raise InputError(None, name, f"must be ({n}, {width}), got {arr.shape}")
        if not np.isfinite(arr).all():
            raise InputError(None, name, "contains NaN or Inf")


def encode_payload(msg: Frame) -> bytes:
    """The payload bytes of ``msg`` (no header, CRC or COBS)."""
    if isinstance(msg, ImuSample):
        _check_imu(msg)
        status = np.full(len(msg.site_ids), STATUS_VALID, np.uint8) if msg.status is None else msg.status
        q, a, g, st = quantize_imu(msg.quat_wxyz, msg.acc_m_s2, msg.gyro_rad_s, status)
        return imu_payload_raw(np.asarray(msg.site_ids, np.uint8), st, q, a, g)
    if isinstance(msg, UnknownFrame):
        return bytes(msg.payload)
    codec = _CODECS[msg.msg_type]
    values = {n: getattr(msg, n) for n, _, _, _ in codec.fields if n not in codec.count_fields}
    return codec.pack(values)


def message_frame(msg: Frame, version: int | None = None) -> bytes:
    """The decoded frame (header + payload + CRC) of ``msg``; ``version`` overrides the header byte."""
    if version is None:
        version = msg.version if isinstance(msg, UnknownFrame) else framing.VERSION_BYTE
    return framing.build_frame(msg.msg_type, msg.seq, msg.timestamp_us, encode_payload(msg), version)


def encode_message(msg: Frame, version: int | None = None) -> bytes:
    """Wire bytes of ``msg``: COBS-encoded frame + 0x00 delimiter. Raises InputError on bad values."""
    return framing.cobs_encode(message_frame(msg, version)) + b"\x00"


def parse_payload(version: int, msg_type: int, seq: int, timestamp_us: int, payload: bytes) -> Frame | None:
    """The typed message of a CRC-checked frame, or None if the payload is malformed for its type.

    Payloads longer than the v1 layout are accepted (newer minor versions append fields); an
    unknown ``msg_type`` gives an :class:`UnknownFrame`. Never raises. :func:`decode_payload`
    says why a payload is malformed.
    """
    msg = decode_payload(version, msg_type, seq, timestamp_us, payload)
    return None if isinstance(msg, MalformedFrame) else msg


def decode_payload(version: int, msg_type: int, seq: int, timestamp_us: int,
                   payload: bytes) -> Frame | MalformedFrame:
    """:func:`parse_payload`, with a :class:`MalformedFrame` saying why instead of None. Never raises."""
    def malformed(field_name: str, reason: str) -> MalformedFrame:
        return MalformedFrame(seq, timestamp_us, msg_type, field_name, f"{message_name(msg_type)}: {reason}",
                              time_us=timestamp_us)

    if msg_type == MsgType.IMU_SAMPLE:
        # The same checks, in the same order, as the vectorised decoder (capture.py).
        if len(payload) < IMU_FIXED_LEN:
            return malformed("length", f"payload of {len(payload)} bytes, the v1 layout needs {IMU_FIXED_LEN}")
        n, flags = payload[0], payload[1]
        if not IMU_MIN_SENSORS <= n <= IMU_MAX_SENSORS:
            return malformed("sensor_count", f"sensor_count {n} outside {IMU_MIN_SENSORS}..{IMU_MAX_SENSORS}")
        has_gyro = bool(flags & IMU_FLAG_HAS_GYRO)
        dt = IMU_DTYPES[has_gyro]
        if len(payload) < IMU_FIXED_LEN + n * dt.itemsize:
            return malformed("length", f"payload of {len(payload)} bytes, {n} sensors need "
                                       f"{IMU_FIXED_LEN + n * dt.itemsize}")
        rec = np.frombuffer(payload, dtype=dt, count=n, offset=IMU_FIXED_LEN)
        return ImuSample(
            seq=seq, timestamp_us=timestamp_us, site_ids=rec["site_id"].copy(),
            quat_wxyz=rec["quat_wxyz"] / float(QUAT_LSB_PER_UNIT), acc_m_s2=rec["acc_m_s2"] / float(ACC_LSB_PER_M_S2),
            gyro_rad_s=rec["gyro_rad_s"] / float(GYRO_LSB_PER_RAD_S) if has_gyro else None,
            status=rec["status"].copy(), time_us=timestamp_us)
    codec = _CODECS.get(msg_type)
    if codec is None:
        return UnknownFrame(seq, timestamp_us, msg_type, version, bytes(payload), time_us=timestamp_us)
    values = codec.unpack(payload)
    if isinstance(values, tuple):
        return malformed(*values)
    if msg_type == MsgType.DEVICE_INFO:
        values.pop("sensor_count")
        return DeviceInfo(seq=seq, timestamp_us=timestamp_us, protocol_minor=version & 0x0F, time_us=timestamp_us,
                          **values)
    if msg_type == MsgType.STATUS:
        return Status(seq=seq, timestamp_us=timestamp_us, time_us=timestamp_us, **values)
    if msg_type == MsgType.ACK:
        return Ack(seq=seq, timestamp_us=timestamp_us, time_us=timestamp_us, **values)
    return Command(seq=seq, timestamp_us=timestamp_us, kind=MsgType(msg_type), time_us=timestamp_us, **values)


def check_frame(raw: bytes) -> tuple[str, tuple[int, int, int, int] | None]:
    """Validate a decoded frame: ``("ok", header)`` or ``("length"|"crc"|"version", None)``."""
    n = len(raw)
    if n < framing.MIN_FRAME_LEN or n > framing.MAX_FRAME_LEN:
        return "length", None
    if framing.crc16_ccitt_false(memoryview(raw)[:-2]) != (raw[-2] | (raw[-1] << 8)):
        return "crc", None
    header = framing.unpack_header(raw)
    if header[0] >> 4 != layout.VERSION_MAJOR:
        return "version", None
    return "ok", header


def parse_frame(raw: bytes) -> Frame:
    """Decode one decoded (un-COBSed) frame; raises :class:`FrameError` when it is unusable.

    For streams use :class:`~poseaug_stream.stream.protocol.decoder.StreamDecoder`, which never raises.
    """
    kind, header = check_frame(bytes(raw))
    if header is None:
        raise FrameError(kind, f"{len(raw)}-byte frame rejected")
    version, msg_type, seq, ts = header
    msg = decode_payload(version, msg_type, seq, ts, bytes(raw[framing.HEADER_LEN:-framing.CRC_LEN]))
    if isinstance(msg, MalformedFrame):
        raise FrameError("malformed", msg.reason)
    return msg
