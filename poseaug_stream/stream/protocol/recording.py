"""Recording files for ``firmware_protocol/tools/virtual_device`` (``.pimu``), and its expected output.

Format (little-endian; PROTOCOL.md "Recording file"): 28-byte header ``b"PAIMUREC"``, u16
version 1, u8 sensor_count (1..8), u8 flags (bit 0: gyro), u32 rate in millihertz, u32
sample_count, u8 site_ids[8] (255 = unused); then per sample u32 timestamp_us and per sensor
u8 status, i16 quat_wxyz[4], i16 acc[3], i16 gyro[3] (if flagged). Values are already in wire
fixed point, so the C program needs no float parsing and its output is exactly predictable.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from poseaug_stream.errors import InputError
from poseaug_stream.utils.input_files import read_input_bytes
from poseaug_stream.stream.protocol.capture import _sequence_arrays, encode_imu_raw
from poseaug_stream.stream.protocol.messages import (DEVICE_FLAG_HAS_GYRO, DEVICE_FLAG_STREAMING, MAX_SENSORS,
                                                     SITE_UNASSIGNED, STATUS_VALID, DeviceInfo, encode_message,
                                                     quantize_imu)
from poseaug_stream.utils.atomic import atomic_write_bytes

RECORDING_MAGIC = b"PAIMUREC"
RECORDING_VERSION = 1
_HEADER = struct.Struct("<8sHBBII8s")
#: What virtual_device reports in its device_info frame.
VIRTUAL_DEVICE_ID = 0x56444556  # "VDEV"
VIRTUAL_DEVICE_FIRMWARE = (0, 1, 0)
VIRTUAL_DEVICE_MAX_RATE_HZ = 1000


@dataclass(eq=False)
class DeviceRecording:
    """T samples of N sensors in wire fixed point, as virtual_device plays them.

    Attributes: rate_hz; site_ids (N,) uint8; timestamps_us (T,) uint32; status (T, N) uint8;
    quat_q14 (T, N, 4) int16 (wxyz, 16384 = 1); acc_raw (T, N, 3) int16 (200 per m/s^2);
    gyro_raw (T, N, 3) int16 (512 per rad/s) or None.
    """

    rate_hz: float
    site_ids: np.ndarray
    timestamps_us: np.ndarray
    status: np.ndarray
    quat_q14: np.ndarray
    acc_raw: np.ndarray
    gyro_raw: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.site_ids = np.asarray(self.site_ids, np.uint8)
        self.timestamps_us = np.asarray(self.timestamps_us, np.int64).astype(np.uint32)
        n, t = len(self.site_ids), len(self.timestamps_us)
        if not 0 < n <= MAX_SENSORS:
            raise InputError("recording", "site_ids", f"need 1..{MAX_SENSORS} sensors, got {n}")
        if not (np.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise InputError("recording", "rate_hz", f"must be > 0, got {self.rate_hz}")
        shapes = (("status", (t, n)), ("quat_q14", (t, n, 4)), ("acc_raw", (t, n, 3)), ("gyro_raw", (t, n, 3)))
        for name, shape in shapes:
            arr = getattr(self, name)
            if arr is None:
                continue
            if np.shape(arr) != shape:
                raise InputError("recording", name, f"must be {shape}, got {np.shape(arr)}")
            setattr(self, name, np.asarray(arr, np.uint8 if name == "status" else np.int16))

    @property
    def num_samples(self) -> int:
        return int(len(self.timestamps_us))

    @property
    def rate_mhz(self) -> int:
        return int(round(self.rate_hz * 1000))


def recording_from_arrays(timestamps_us: np.ndarray, site_ids: np.ndarray, quat_wxyz: np.ndarray,
                          acc_m_s2: np.ndarray, gyro_rad_s: np.ndarray | None = None,
                          status: np.ndarray | None = None, rate_hz: float = 60.0) -> DeviceRecording:
    """Quantise float samples (wxyz, sensor-frame specific force m/s^2, rad/s) into a recording."""
    quat_wxyz = np.asarray(quat_wxyz, np.float64)
    t, n = quat_wxyz.shape[:2]
    st = np.full((t, n), STATUS_VALID, np.uint8) if status is None else status
    q, a, g, st = quantize_imu(quat_wxyz, acc_m_s2, gyro_rad_s, st)
    return DeviceRecording(rate_hz, site_ids, timestamps_us, st, q, a, g)


def recording_from_imu_sequence(imu, site_ids: np.ndarray | None = None) -> DeviceRecording:
    """An ImuSequence with ``frame="sensor"`` as a recording (timestamps from 0 us)."""
    quat, sites, ts = _sequence_arrays(imu, site_ids, 0)
    return recording_from_arrays(ts, sites, quat, imu.acc_m_s2, imu.gyro_rad_s, rate_hz=imu.fps)


def _sensor_fields(has_gyro: bool) -> list:
    base = [("status", "u1"), ("quat", "<i2", (4,)), ("acc", "<i2", (3,))]
    return base + ([("gyro", "<i2", (3,))] if has_gyro else [])


def recording_bytes(rec: DeviceRecording) -> bytes:
    """The ``.pimu`` file content of ``rec``."""
    n = len(rec.site_ids)
    has_gyro = rec.gyro_raw is not None
    sites = bytes(rec.site_ids.tolist()) + bytes([SITE_UNASSIGNED] * (MAX_SENSORS - n))
    head = _HEADER.pack(RECORDING_MAGIC, RECORDING_VERSION, n, 1 if has_gyro else 0, rec.rate_mhz,
                        rec.num_samples, sites)
    fields = _sensor_fields(has_gyro)
    body = np.zeros(rec.num_samples, dtype=[("t", "<u4"), ("s", fields, (n,))])
    body["t"] = rec.timestamps_us
    body["s"]["status"], body["s"]["quat"], body["s"]["acc"] = rec.status, rec.quat_q14, rec.acc_raw
    if has_gyro:
        body["s"]["gyro"] = rec.gyro_raw
    return head + body.tobytes()


def save_recording(path: str | Path, rec: DeviceRecording) -> None:
    """Write ``rec`` as a ``.pimu`` file atomically."""
    atomic_write_bytes(path, recording_bytes(rec))


def load_recording(path: str | Path) -> DeviceRecording:
    """Read a ``.pimu`` file; raises :class:`InputError` naming the field that is wrong."""
    path = Path(path)
    data = read_input_bytes(path)
    if len(data) < _HEADER.size:
        raise InputError(path, "header", f"file has {len(data)} bytes, the header alone is {_HEADER.size}")
    magic, version, n, flags, rate_mhz, count, sites = _HEADER.unpack_from(data)
    if magic != RECORDING_MAGIC:
        raise InputError(path, "magic", f"expected {RECORDING_MAGIC!r}, got {magic!r}")
    if version != RECORDING_VERSION:
        raise InputError(path, "version", f"unsupported version {version}")
    if not 0 < n <= MAX_SENSORS or rate_mhz == 0:
        raise InputError(path, "sensor_count", f"sensor_count {n} / rate {rate_mhz} mHz out of range")
    has_gyro = bool(flags & 1)
    fields = _sensor_fields(has_gyro)
    dt = np.dtype([("t", "<u4"), ("s", fields, (n,))])
    if len(data) - _HEADER.size < count * dt.itemsize:
        raise InputError(path, "sample_count", f"{count} samples announced, file holds fewer")
    body = np.frombuffer(data, dtype=dt, count=count, offset=_HEADER.size)
    return DeviceRecording(rate_mhz / 1000.0, np.frombuffer(sites[:n], np.uint8), body["t"], body["s"]["status"],
                           body["s"]["quat"], body["s"]["acc"], body["s"]["gyro"] if has_gyro else None)


def virtual_device_info(rec: DeviceRecording, seq: int, timestamp_us: int, streaming: bool = True) -> DeviceInfo:
    """The device_info frame virtual_device sends for ``rec``."""
    flags = (DEVICE_FLAG_HAS_GYRO if rec.gyro_raw is not None else 0) | (DEVICE_FLAG_STREAMING if streaming else 0)
    return DeviceInfo(seq=seq & 0xFFFF, timestamp_us=timestamp_us & 0xFFFFFFFF, fw_major=VIRTUAL_DEVICE_FIRMWARE[0],
                      fw_minor=VIRTUAL_DEVICE_FIRMWARE[1], fw_patch=VIRTUAL_DEVICE_FIRMWARE[2],
                      sample_rate_hz=max(1, (rec.rate_mhz + 500) // 1000), max_rate_hz=VIRTUAL_DEVICE_MAX_RATE_HZ,
                      acc_range_g=16, flags=flags, gyro_range_dps=2000, device_id=VIRTUAL_DEVICE_ID,
                      site_ids=tuple(int(i) for i in rec.site_ids))


def virtual_device_output(rec: DeviceRecording, start_seq: int = 0, loops: int = 1, send_info: bool = True) -> bytes:
    """The exact bytes ``virtual_device [--start-seq S] [--loops L] [--no-info]`` writes for ``rec``.

    Loop k shifts the recorded timestamps by ``k * (span + period)``, period = floor(1e9 / rate_mHz) us.
    """
    out = bytearray()
    seq = start_seq
    ts0 = int(rec.timestamps_us[0]) if rec.num_samples else 0
    if send_info:
        out += encode_message(virtual_device_info(rec, seq, ts0))
        seq += 1
    if rec.num_samples == 0:
        return bytes(out)
    span = int(rec.timestamps_us[-1]) - ts0
    period = 1_000_000_000 // rec.rate_mhz
    for k in range(loops):
        ts = rec.timestamps_us.astype(np.int64) + k * (span + period)
        seqs = seq + np.arange(rec.num_samples)
        out += encode_imu_raw(seqs, ts, rec.site_ids, rec.status, rec.quat_q14, rec.acc_raw, rec.gyro_raw)
        seq += rec.num_samples
    return bytes(out)
