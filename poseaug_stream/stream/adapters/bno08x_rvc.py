"""BNO08x UART-RVC adapter: the sensor's 19-byte frames -> :class:`ImuSample` records.

In RVC mode (PS0 high) a BNO080/BNO085/BNO086 streams at 100 Hz, 115200 baud, frames of
``0xAA 0xAA, index u8, yaw, pitch, roll (i16, 0.01 deg), ax, ay, az (i16, 0.001 g),
motion intent u8, motion request u8, reserved u8, checksum u8`` where the checksum is the sum
of bytes 2..17 modulo 256. Orientation is yaw-pitch-roll (R = Rz Ry Rx, sensor-to-world, z up).
RVC has no gyroscope, so ``gyro_rad_s`` is None. Whether the acceleration includes gravity
depends on the sensor firmware: the default (``acc_includes_gravity=True``) passes it through
as specific force; with False, gravity is added back from the orientation so the output is
always sensor-frame specific force, as on our wire.
"""

from __future__ import annotations

import numpy as np

from poseaug_stream.stream.adapters.common import (STANDARD_GRAVITY_M_S2, euler_zyx_deg_to_quat_wxyz,
                                                   gravity_in_sensor_m_s2)
from poseaug_stream.stream.protocol.base import Decoder
from poseaug_stream.stream.protocol.messages import STATUS_VALID, ImuSample, MsgType
from poseaug_stream.stream.protocol.sequence import SequenceTracker
from poseaug_stream.stream.protocol.stats import DecoderStats

RVC_FRAME_LEN = 19
RVC_HEADER = b"\xaa\xaa"
RVC_RATE_HZ = 100.0
RVC_DEG_PER_LSB = 0.01
RVC_G_PER_LSB = 0.001


class Bno08xRvcDecoder(Decoder):
    """``feed(bytes) -> list[ImuSample]`` (one sensor per sample, at ``site_id``). Never raises.

    ``seq`` follows the sensor's 8-bit frame index (gaps counted in ``stats.dropped_frames`` by
    the sequence tracker); ``timestamp_us`` is frame count * 1e6 / ``rate_hz`` (RVC sends no
    clock), ``time_us`` its unwrapped value.
    Counters: every 19-byte candidate after a header is one ``frames_seen``; a bad checksum is
    one ``crc_errors`` (and ``resyncs``); bytes skipped are ``bytes_discarded``.
    """

    def __init__(self, site_id: int = 0, acc_includes_gravity: bool = True, rate_hz: float = RVC_RATE_HZ):
        self.site_id = int(site_id)
        self.acc_includes_gravity = acc_includes_gravity
        self.rate_hz = float(rate_hz)
        self.stats = DecoderStats()
        self.sequence = SequenceTracker()
        self.reset()

    @property
    def pending_bytes(self) -> int:
        return len(self._buf)

    def reset(self) -> None:
        self._buf = bytearray()
        self._last_index: int | None = None
        self._count = 0
        self.sequence.new_link()

    def feed(self, data: bytes | bytearray | memoryview) -> list[ImuSample]:
        buf = self._buf
        buf += data
        self.stats.bytes_in += len(data)
        out: list[ImuSample] = []
        i = 0
        while True:
            j = buf.find(RVC_HEADER, i)
            if j < 0:
                # keep a trailing 0xAA: it may be the first header byte of the next frame
                end = len(buf) - 1 if buf[-1:] == b"\xaa" else len(buf)
                self.stats.bytes_discarded += max(0, end - i)
                i = max(i, end)
                break
            if len(buf) - j < RVC_FRAME_LEN:
                self.stats.bytes_discarded += j - i
                i = j
                break
            frame = bytes(buf[j:j + RVC_FRAME_LEN])
            self.stats.frames_seen += 1
            if sum(frame[2:18]) & 0xFF != frame[18]:
                # a false header inside data, or a corrupted frame: search again one byte on
                self.stats.crc_errors += 1
                self.stats.resyncs += 1
                self.stats.bytes_discarded += j - i + 1
                i = j + 1
                continue
            self.stats.bytes_discarded += j - i
            sample = self._sample(frame)
            sample.time_us = self.sequence.step(sample.seq, sample.timestamp_us, self.stats)
            out.append(sample)  # never a duplicate: the frame count only moves forward
            i = j + RVC_FRAME_LEN
        del buf[:i]
        if out:
            self.stats.frames += len(out)
            self.stats.count_type(MsgType.IMU_SAMPLE, len(out))
        return out

    def _sample(self, frame: bytes) -> ImuSample:
        index = frame[2]
        vals = np.frombuffer(frame, dtype="<i2", count=6, offset=3).astype(np.float64)
        step = 1 if self._last_index is None else (index - self._last_index) & 0xFF
        if step == 0:  # a repeated index: treat as the next frame rather than going back in time
            step = 1
        self._last_index = index
        self._count += step
        yaw, pitch, roll = vals[:3] * RVC_DEG_PER_LSB
        quat = euler_zyx_deg_to_quat_wxyz(yaw, pitch, roll)
        acc = vals[3:] * RVC_G_PER_LSB * STANDARD_GRAVITY_M_S2
        if not self.acc_includes_gravity:
            acc = acc + gravity_in_sensor_m_s2(quat)
        t_us = int(round((self._count - 1) * 1e6 / self.rate_hz))
        return ImuSample(seq=(self._count - 1) & 0xFFFF, timestamp_us=t_us & 0xFFFFFFFF,
                         site_ids=np.array([self.site_id], np.uint8), quat_wxyz=quat[None, :], acc_m_s2=acc[None, :],
                         gyro_rad_s=None, status=np.array([STATUS_VALID], np.uint8))
