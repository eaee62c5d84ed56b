"""WitMotion WT901-style adapter: 11-byte ``0x55`` packets -> :class:`ImuSample` records.

Packet: ``0x55, type, 4 x i16 LE, checksum`` with checksum = sum of the first 10 bytes modulo
256. Types used: 0x51 acceleration (a = raw / 32768 * 16 g, includes gravity: specific force),
0x52 angular rate (w = raw / 32768 * 2000 deg/s), 0x53 angles (roll, pitch, yaw = raw / 32768 *
180 deg, order R = Rz(yaw) Ry(pitch) Rx(roll)), 0x59 quaternion (q0..q3 = raw / 32768, q0 = w),
0x50 on-chip time. A sample is emitted at each orientation packet (0x53, or 0x59 with
``orientation="quaternion"``) from the latest acceleration and angular rate received since the
previous sample; other types (magnetometer, pressure, GPS, ...) are counted and ignored.
"""

from __future__ import annotations

import numpy as np

from poseaug_stream.stream.adapters.common import STANDARD_GRAVITY_M_S2, euler_zyx_deg_to_quat_wxyz
from poseaug_stream.stream.protocol.base import Decoder
from poseaug_stream.stream.protocol.messages import (STATUS_ACC_CLIPPED, STATUS_GYRO_CLIPPED, STATUS_VALID, ImuSample,
                                                     MsgType)
from poseaug_stream.stream.protocol.sequence import SequenceTracker
from poseaug_stream.stream.protocol.stats import DecoderStats

WIT_PACKET_LEN = 11
WIT_HEADER = 0x55
WIT_TIME, WIT_ACC, WIT_GYRO, WIT_ANGLE, WIT_QUAT = 0x50, 0x51, 0x52, 0x53, 0x59
ORIENTATIONS = ("euler", "quaternion")


class WitMotionDecoder(Decoder):
    """``feed(bytes) -> list[ImuSample]`` (one sensor per sample, at ``site_id``). Never raises.

    Times: ``timestamp_us`` from the 0x50 time packet (time of day, ms resolution, modulo 2^32)
    when the sensor sends it, else ``sample index * 1e6 / rate_hz``; ``time_us`` is its
    unwrapped value from the sequence tracker. Saturated raw values set the ``*_clipped`` bits.
    Counters: every 11-byte candidate after a header is one ``frames_seen``; a bad checksum is
    one ``crc_errors`` (and ``resyncs``); good packets per type in ``packets_by_type``.
    """

    def __init__(self, site_id: int = 0, orientation: str = "euler", rate_hz: float = 100.0,
                 acc_range_g: float = 16.0, gyro_range_dps: float = 2000.0):
        if orientation not in ORIENTATIONS:
            raise ValueError(f"orientation must be one of {ORIENTATIONS}, got {orientation!r}")
        self.site_id = int(site_id)
        self.emit_on = WIT_ANGLE if orientation == "euler" else WIT_QUAT
        self.rate_hz = float(rate_hz)
        self.acc_scale = acc_range_g * STANDARD_GRAVITY_M_S2 / 32768.0
        self.gyro_scale = np.radians(gyro_range_dps) / 32768.0
        self.stats = DecoderStats()
        self.sequence = SequenceTracker()
        self.packets_by_type: dict[int, int] = {}
        self.reset()

    @property
    def pending_bytes(self) -> int:
        return len(self._buf)

    def reset(self) -> None:
        self._buf = bytearray()
        self._acc: np.ndarray | None = None
        self._gyro: np.ndarray | None = None
        self._status = STATUS_VALID
        self._clock_us: int | None = None
        self._count = 0
        self.sequence.new_link()

    def feed(self, data: bytes | bytearray | memoryview) -> list[ImuSample]:
        buf = self._buf
        buf += data
        self.stats.bytes_in += len(data)
        out: list[ImuSample] = []
        i = 0
        while True:
            j = buf.find(WIT_HEADER, i)
            if j < 0:
                self.stats.bytes_discarded += len(buf) - i
                i = len(buf)
                break
            if len(buf) - j < WIT_PACKET_LEN:
                self.stats.bytes_discarded += j - i
                i = j
                break
            pkt = bytes(buf[j:j + WIT_PACKET_LEN])
            self.stats.frames_seen += 1
            if sum(pkt[:10]) & 0xFF != pkt[10]:
                self.stats.crc_errors += 1
                self.stats.resyncs += 1
                self.stats.bytes_discarded += j - i + 1
                i = j + 1
                continue
            self.stats.bytes_discarded += j - i
            self.packets_by_type[pkt[1]] = self.packets_by_type.get(pkt[1], 0) + 1
            sample = self._packet(pkt)
            if sample is not None:
                sample.time_us = self.sequence.step(sample.seq, sample.timestamp_us, self.stats)
                out.append(sample)  # never a duplicate: the sample count only moves forward
            i = j + WIT_PACKET_LEN
        del buf[:i]
        if out:
            self.stats.frames += len(out)
            self.stats.count_type(MsgType.IMU_SAMPLE, len(out))
        return out

    def _packet(self, pkt: bytes) -> ImuSample | None:
        kind = pkt[1]
        raw = np.frombuffer(pkt, dtype="<i2", count=4, offset=2)
        if kind == WIT_ACC:
            self._acc = raw[:3] * self.acc_scale
            if (np.abs(raw[:3].astype(np.int32)) >= 32767).any():
                self._status |= STATUS_ACC_CLIPPED
        elif kind == WIT_GYRO:
            self._gyro = raw[:3] * self.gyro_scale
            if (np.abs(raw[:3].astype(np.int32)) >= 32767).any():
                self._status |= STATUS_GYRO_CLIPPED
        elif kind == WIT_TIME:
            hh, mm, ss = pkt[5], pkt[6], pkt[7]
            ms = pkt[8] | (pkt[9] << 8)
            self._clock_us = ((hh * 60 + mm) * 60 + ss) * 1_000_000 + ms * 1000
        elif kind == self.emit_on:
            return self._emit(raw)
        return None

    def _emit(self, raw: np.ndarray) -> ImuSample | None:
        if self._acc is None:
            self.stats.incomplete += 1
            return None
        if self.emit_on == WIT_ANGLE:
            roll, pitch, yaw = raw[:3] * (180.0 / 32768.0)
            quat = euler_zyx_deg_to_quat_wxyz(yaw, pitch, roll)
        else:
            quat = raw / 32768.0
            quat = -quat if quat[0] < 0 else quat
        t_us = self._clock_us if self._clock_us is not None else int(round(self._count * 1e6 / self.rate_hz))
        sample = ImuSample(seq=self._count & 0xFFFF, timestamp_us=t_us & 0xFFFFFFFF,
                           site_ids=np.array([self.site_id], np.uint8), quat_wxyz=quat[None, :].astype(np.float64),
                           acc_m_s2=self._acc[None, :], gyro_rad_s=None if self._gyro is None else self._gyro[None, :],
                           status=np.array([self._status], np.uint8))
        self._count += 1
        self._acc, self._gyro, self._clock_us, self._status = None, None, None, STATUS_VALID
        return sample
