"""Gap filling and the device-to-host clock mapping."""

from __future__ import annotations

import numpy as np
import pytest

from poseaug_stream.body.rotations import axis_angle_to_matrix, matrix_to_quat_wxyz, quat_wxyz_to_matrix
from poseaug_stream.stream.protocol.messages import STATUS_STALE, ImuSample
from poseaug_stream.stream.sync import ClockMapper, fill_samples, missing_samples, slerp_wxyz


def test_missing_samples():
    assert missing_samples(0, 16_667, 16_666.7) == 0
    assert missing_samples(0, 4 * 16_667, 16_666.7) == 3
    assert missing_samples(0, 16_000, 16_666.7) == 0  # jittered but in order
    assert missing_samples(100, 50, 16_666.7) == 0


def _sample(q, acc, t, gyro=None):
    return ImuSample(seq=1, timestamp_us=t, site_ids=np.arange(len(q), dtype=np.uint8), quat_wxyz=q, acc_m_s2=acc,
                     gyro_rad_s=gyro, status=np.ones(len(q), np.uint8), time_us=t)


def test_fill_hold_and_interpolate(rng):
    r0 = axis_angle_to_matrix(rng.normal(size=(6, 3)))
    step = axis_angle_to_matrix(np.array([0.0, 0.4, 0.0]) * np.ones((6, 1)))
    r1 = r0 @ step
    a0, a1 = rng.normal(size=(6, 3)), rng.normal(size=(6, 3))
    prev = _sample(matrix_to_quat_wxyz(r0), a0, 1_000_000, np.zeros((6, 3)))
    cur = _sample(matrix_to_quat_wxyz(r1), a1, 1_000_000 + 4 * 16_667, np.ones((6, 3)))
    hold = fill_samples(prev, cur, 3, "hold")
    assert len(hold) == 3 and all(np.array_equal(h.quat_wxyz, prev.quat_wxyz) for h in hold)
    assert [h.time_us for h in hold] == [1_016_667, 1_033_334, 1_050_000] or \
        np.allclose([h.time_us for h in hold], 1_000_000 + np.arange(1, 4) * 16_667, atol=1)
    assert all(h.seq == -1 and (h.status & STATUS_STALE).all() for h in hold)
    interp = fill_samples(prev, cur, 3, "interpolate")
    for k, s in enumerate(interp, start=1):
        want = r0 @ axis_angle_to_matrix(np.array([0.0, 0.4 * k / 4, 0.0]) * np.ones((6, 1)))
        np.testing.assert_allclose(quat_wxyz_to_matrix(s.quat_wxyz), want, atol=1e-9)
        np.testing.assert_allclose(s.acc_m_s2, a0 + (a1 - a0) * k / 4)
        np.testing.assert_allclose(s.gyro_rad_s, k / 4)
    assert fill_samples(prev, cur, 0) == []
    with pytest.raises(ValueError):
        fill_samples(prev, cur, 1, "extrapolate")


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_slerp_matches_a_naive_rotation_power(rng, dtype):
    q0 = rng.normal(size=(6, 4))
    q0 /= np.linalg.norm(q0, axis=-1, keepdims=True)
    q1 = -q0 + rng.normal(0, 0.3, (6, 4))  # the far hemisphere: the short way round is taken
    q1 /= np.linalg.norm(q1, axis=-1, keepdims=True)
    from scipy.spatial.transform import Rotation

    for w in (0.0, 0.25, 0.5, 1.0):
        out = slerp_wxyz(q0.astype(dtype), q1.astype(dtype), w)
        for i in range(6):
            a = Rotation.from_quat(q0[i], scalar_first=True)
            b = Rotation.from_quat(q1[i], scalar_first=True)
            naive = a * Rotation.from_rotvec((a.inv() * b).as_rotvec() * w)
            np.testing.assert_allclose(quat_wxyz_to_matrix(out[i]), naive.as_matrix(),
                                       atol=1e-5 if dtype == np.float32 else 1e-9)


def test_clock_mapper_finds_offset_and_drift_under_jitter(rng):
    drift_ppm, offset_s = 120.0, 1234.5
    n = 60 * 40  # 40 s at 60 Hz
    device = np.arange(n) / 60.0
    send = offset_s + device * (1 + drift_ppm * 1e-6)
    delay = 0.002 + rng.exponential(0.003, n)  # 2 ms minimum transport delay plus jitter
    mapper = ClockMapper()
    for d, h in zip(device, send + delay):
        mapper.update(d, h)
    assert abs(mapper.drift_ppm - drift_ppm) < 10.0
    mapped = np.array([mapper.to_host(d) for d in device[-600:]])
    err = mapped - (send[-600:] + 0.002)
    assert np.abs(err).max() < 0.5e-3  # mapped times are free of the ms-scale jitter
    assert np.std(mapped - send[-600:]) < 1e-4 < np.std(delay)
    assert ClockMapper().to_host(3.0) == 3.0
