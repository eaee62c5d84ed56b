"""Deterministic synthetic IMU streams for tests, benchmarks and demos (no hardware, no data files).

Values look like a worn sensor: unit quaternions drifting smoothly, gravity plus motion in the
accelerometer, a few rad/s of rotation. Quaternions wxyz, sensor-frame specific force in m/s^2.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from poseaug_stream.stream.protocol.capture import encode_imu_arrays
from poseaug_stream.stream.protocol.messages import SENSOR_SITES, sites_to_ids
from poseaug_stream.units import STANDARD_GRAVITY_M_S2


@dataclass(eq=False)
class SyntheticImu:
    """F frames of N sensors: seq (F,), timestamp_us (F,) (both wrapped), site_ids (N,),
    quat_wxyz (F, N, 4), acc_m_s2 (F, N, 3), gyro_rad_s (F, N, 3) or None."""

    seq: np.ndarray
    timestamp_us: np.ndarray
    site_ids: np.ndarray
    quat_wxyz: np.ndarray
    acc_m_s2: np.ndarray
    gyro_rad_s: np.ndarray | None

    def wire(self) -> bytes:
        """The whole stream as wire bytes."""
        return encode_imu_arrays(self.seq, self.timestamp_us, self.site_ids, self.quat_wxyz, self.acc_m_s2,
                                 self.gyro_rad_s)

    def wire_frames(self) -> list[bytes]:
        """The wire bytes of each frame separately (delimiter included)."""
        data = self.wire()
        size = len(data) // len(self.seq)
        return [data[i:i + size] for i in range(0, len(data), size)]


def synthetic_imu(n_frames: int, n_sensors: int = 6, gyro: bool = True, seed: int = 0, start_seq: int = 0,
                  start_timestamp_us: int = 0, rate_hz: float = 60.0) -> SyntheticImu:
    """A smooth random-walk capture of ``n_frames`` samples (seeded, so byte-reproducible)."""
    rng = np.random.default_rng(seed)
    f, n = n_frames, n_sensors
    q = rng.normal(size=(n, 4)) + np.cumsum(rng.normal(scale=0.02, size=(f, n, 4)), axis=0)
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    q *= np.where(q[..., :1] < 0, -1.0, 1.0)
    acc = np.array([0.0, 0.0, STANDARD_GRAVITY_M_S2]) + np.cumsum(rng.normal(scale=0.3, size=(f, n, 3)), axis=0) * 0.2
    gy = rng.normal(scale=2.0, size=(f, n, 3)) if gyro else None
    sites = sites_to_ids(SENSOR_SITES[:n]) if n <= len(SENSOR_SITES) else np.arange(n, dtype=np.uint8)
    seq = (start_seq + np.arange(f)) & 0xFFFF
    ts = (start_timestamp_us + np.rint(np.arange(f) * 1e6 / rate_hz).astype(np.int64)) & 0xFFFFFFFF
    return SyntheticImu(seq, ts, sites, q, acc, gy)
