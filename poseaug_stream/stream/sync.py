"""Timing of the live stream: gap filling and the device-to-host clock.

Sequence numbers and the device clock are tracked in one place, the decoder's
:class:`~poseaug_stream.stream.protocol.sequence.SequenceTracker` (PROTOCOL.md section 2), over
all connections of a source; what reaches the pipeline carries its unwrapped ``time_us``.

- :func:`missing_samples` and :func:`fill_samples`: a gap between two IMU samples is filled with
  ``n`` samples at the missing times, either **hold** (repeat the last sample before the gap) or
  **interpolate** (slerp of each quaternion, linear in acceleration and angular rate, between the
  samples on either side). The gap is only known when the sample after it arrives, so both
  policies emit the fill right before that sample; interpolation therefore costs no extra delay.
  Filled samples carry the ``stale`` status bit and ``seq = -1``. Gaps longer than the
  pipeline's ``max_fill`` are not filled (the model just continues).
- :class:`ClockMapper` estimates offset and drift between the device clock and the host clock
  from (device time, host arrival time) pairs. Arrival = send time + transport delay with a
  positive, jittery delay, so the fit goes through the *lower envelope*: the smallest offset in
  each ``bucket_s`` of device time, least squares over the last ``window`` buckets. Mapped
  times are therefore free of transport jitter (they include only the link's minimum delay).

Quaternions wxyz; times: device microseconds, host seconds.
"""

from __future__ import annotations

from collections import deque
from dataclasses import replace

import numpy as np

from poseaug_stream.stream.protocol.messages import STATUS_STALE, ImuSample

GAP_POLICIES = ("hold", "interpolate")


def missing_samples(prev_time_us: int, cur_time_us: int, period_us: float) -> int:
    """Number of samples missing between two sample times at ``period_us`` (0 when in order)."""
    if period_us <= 0:
        return 0
    return max(0, int(round((cur_time_us - prev_time_us) / period_us)) - 1)


def slerp_wxyz(q0: np.ndarray, q1: np.ndarray, w: float) -> np.ndarray:
    """(N, 4) x2 unit quaternions wxyz, weight ``w`` in [0, 1] -> (N, 4) geodesic interpolation
    (shortest path; normalised linear interpolation when the two are within 1e-6 rad)."""
    q0 = np.asarray(q0, dtype=np.float64)
    q1 = np.asarray(q1, dtype=np.float64)
    dot = np.sum(q0 * q1, axis=-1, keepdims=True)
    q1 = np.where(dot < 0, -q1, q1)
    dot = np.clip(np.abs(dot), -1.0, 1.0)
    theta = np.arccos(dot)
    small = theta < 1e-6
    sin_t = np.where(small, 1.0, np.sin(theta))
    a = np.where(small, 1.0 - w, np.sin((1.0 - w) * theta) / sin_t)
    b = np.where(small, w, np.sin(w * theta) / sin_t)
    out = a * q0 + b * q1
    return out / np.linalg.norm(out, axis=-1, keepdims=True)


def fill_samples(prev: ImuSample, cur: ImuSample, n: int, policy: str = "interpolate") -> list[ImuSample]:
    """``n`` samples for the gap between ``prev`` and ``cur`` (same sensors, ``time_us`` set).

    ``policy="hold"`` repeats ``prev``'s values; ``"interpolate"`` slerps quaternions and
    interpolates acceleration and angular rate linearly at the missing times. Times are evenly
    spaced between the two; every filled sample has ``seq = -1`` and the stale status bit.
    """
    if policy not in GAP_POLICIES:
        raise ValueError(f"policy must be one of {GAP_POLICIES}, got {policy!r}")
    if n <= 0:
        return []
    t0, t1 = int(prev.time_us), int(cur.time_us)
    status = (np.asarray(prev.status if prev.status is not None else np.zeros(prev.num_sensors), np.uint8)
              | np.uint8(STATUS_STALE))
    out = []
    for k in range(1, n + 1):
        w = k / (n + 1)
        t = int(round(t0 + w * (t1 - t0)))
        if policy == "hold":
            quat, acc, gyro = prev.quat_wxyz, prev.acc_m_s2, prev.gyro_rad_s
        else:
            quat = slerp_wxyz(prev.quat_wxyz, cur.quat_wxyz, w)
            acc = (1.0 - w) * prev.acc_m_s2 + w * cur.acc_m_s2
            gyro = None
            if prev.gyro_rad_s is not None and cur.gyro_rad_s is not None:
                gyro = (1.0 - w) * prev.gyro_rad_s + w * cur.gyro_rad_s
        out.append(replace(prev, seq=-1, timestamp_us=t & 0xFFFFFFFF, quat_wxyz=np.array(quat, copy=True),
                           acc_m_s2=np.array(acc, copy=True), gyro_rad_s=None if gyro is None else np.array(gyro),
                           status=status.copy(), time_us=t))
    return out


class ClockMapper:
    """Device clock -> host clock, ``host_s = h0 + x + a + s x`` with ``x = device_s - d0``.

    ``s`` is the drift (``drift_ppm = 1e6 s``) and ``a`` the offset residual, fitted through the
    minimum of ``host - device`` in each ``bucket_s`` of device time over the last ``window``
    buckets (see the module docstring). Before two buckets exist the drift is taken as 0.
    """

    def __init__(self, bucket_s: float = 1.0, window: int = 30):
        if bucket_s <= 0 or window < 2:
            raise ValueError("bucket_s must be > 0 and window >= 2")
        self.bucket_s = float(bucket_s)
        self.window = int(window)
        self.reset()

    def reset(self) -> None:
        self._d0: float | None = None
        self._h0 = 0.0
        self._buckets: deque[tuple[int, float, float]] = deque(maxlen=self.window)  # (index, x, y_min)
        self._a = 0.0
        self._s = 0.0
        self.samples = 0

    @property
    def drift_ppm(self) -> float:
        return self._s * 1e6

    @property
    def offset_s(self) -> float:
        """host - device at the first sample's device time (h0 - d0 + a)."""
        return (self._h0 - (self._d0 or 0.0)) + self._a

    def update(self, device_s: float, host_s: float) -> None:
        if self._d0 is None:
            self._d0, self._h0 = float(device_s), float(host_s)
        x = float(device_s) - self._d0
        y = (float(host_s) - self._h0) - x
        b = int(np.floor(x / self.bucket_s))
        buckets = self._buckets
        self.samples += 1
        if buckets and buckets[-1][0] == b:
            if y < buckets[-1][2]:
                buckets[-1] = (b, x, y)
                if len(buckets) < 3:  # early on, follow every new minimum; later, refit per bucket
                    self._fit()
            return
        buckets.append((b, x, y))
        self._fit()

    def to_host(self, device_s: float) -> float:
        """The host time (s) of device time ``device_s`` (s); identity offset before any update."""
        if self._d0 is None:
            return float(device_s)
        x = float(device_s) - self._d0
        return self._h0 + x + self._a + self._s * x

    def _fit(self) -> None:
        pts = list(self._buckets)
        if len(pts) >= 3:
            pts = pts[:-1]  # the newest bucket is still filling: its minimum is not known yet
        if len(pts) < 2:
            self._a, self._s = pts[-1][2], 0.0
            return
        xs = np.array([p[1] for p in pts])
        ys = np.array([p[2] for p in pts])
        xm, ym = xs.mean(), ys.mean()
        var = float(((xs - xm) ** 2).sum())
        self._s = float(((xs - xm) * (ys - ym)).sum() / var) if var > 0 else 0.0
        # the line through the lowest bucket minimum with that slope: a lower envelope
        self._a = float((ys - self._s * xs).min())
