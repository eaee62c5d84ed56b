"""Fidelity/diversity metrics and jitter against hand-computed values."""

from __future__ import annotations

import numpy as np
import pytest

from poseaug_stream.augment.metrics import (
    FidelityDiversity, ImuFidelity, fidelity_diversity, fidelity_diversity_arrays, imu_fidelity, jitter,
)
from poseaug_stream.body.rotations import axis_angle_to_matrix

from .helpers import single_thread, swing_motion  # noqa: F401 (autouse fixture)


def test_identical_copies_score_zero():
    m = swing_motion(20)
    fd = fidelity_diversity(m, [m, m, m])
    assert fd.e_pos_cm == pytest.approx(0, abs=1e-9) and fd.d_pos_cm == pytest.approx(0, abs=1e-9)
    assert fd.e_rot_deg == pytest.approx(0, abs=1e-4) and fd.d_rot_deg == pytest.approx(0, abs=1e-4)
    assert fd.frames == 20


def test_known_offsets():
    t, j = 5, 24
    gt_pos = np.zeros((t, j, 3))
    gt_rot = np.broadcast_to(np.eye(3), (t, j, 3, 3))
    # two copies displaced by +-1 cm along x, rotated by +-10 deg about z
    aug_pos = np.stack([gt_pos + [0.01, 0, 0], gt_pos - [0.01, 0, 0]])
    aug_rot = np.stack([np.broadcast_to(axis_angle_to_matrix(np.array([0, 0, s * np.radians(10)])), (t, j, 3, 3))
                        for s in (1, -1)])
    fd = fidelity_diversity_arrays(gt_pos, gt_rot, aug_pos, aug_rot)
    assert fd.e_pos_cm == pytest.approx(1.0)
    assert fd.e_rot_deg == pytest.approx(10.0)
    assert fd.d_pos_cm == pytest.approx(np.sqrt(2.0))  # sample std of {+1, -1} cm
    assert fd.d_rot_deg == pytest.approx(10.0 * np.sqrt(2.0))


def test_combine_is_frame_weighted():
    a = FidelityDiversity(1.0, 1.0, 1.0, 1.0, 10)
    b = FidelityDiversity(4.0, 4.0, 4.0, 4.0, 30)
    assert FidelityDiversity.combine([a, b]).e_pos_cm == pytest.approx(3.25)


def test_jitter_of_a_cubic():
    fps = 60.0
    t = np.arange(30) / fps
    pos = np.zeros((30, 2, 3))
    pos[:, :, 0] = (100.0 * t ** 3)[:, None]  # third derivative = 600 m/s^3 = 6 x 100 m/s^3
    assert jitter(pos, fps) == pytest.approx(6.0)
    assert jitter(pos[:3], fps) == 0.0


def test_imu_fidelity_of_identical_copies_is_zero():
    m = swing_motion(60)
    f = imu_fidelity(m, [m, m])
    assert f.frames == 60 and f.acc_rms_source_m_s2.shape == (6,)
    np.testing.assert_allclose(f.acc_rms_copy_m_s2, f.acc_rms_source_m_s2)
    assert f.acc_err_rms_m_s2.max() == pytest.approx(0, abs=1e-12) and f.ori_err_deg.max() < 1e-4
    assert f.acc_err_rel == pytest.approx(0, abs=1e-12) and f.acc_rms_source_m_s2.min() > 0.1


def test_imu_fidelity_sees_a_small_wobble_as_a_large_acceleration_error():
    """A 1 cm, 1 Hz sideways wobble of the whole body: every sensor's acceleration error is the
    wobble's RMS acceleration A (2 pi f)^2 / sqrt(2) = 0.279 m/s^2 (less the n = 4 smoothing's 1.5 %
    and the zeroed end frames), orientations untouched."""
    from dataclasses import replace

    fps, frames, amp_m, f_hz = 60.0, 240, 0.01, 1.0
    m = swing_motion(frames, fps=fps)
    t = np.arange(frames) / fps
    wobble = m.trans_m.copy()
    wobble[:, 0] += amp_m * np.sin(2 * np.pi * f_hz * t)
    f = imu_fidelity(m, [replace(m, trans_m=wobble)])
    expected = amp_m * (2 * np.pi * f_hz) ** 2 / np.sqrt(2) * 0.985 * np.sqrt((frames - 8) / frames)
    np.testing.assert_allclose(f.acc_err_rms_m_s2, expected, rtol=0.04)
    assert f.ori_err_deg.max() < 1e-4
    # combining two clips weights them by frames; RMS values combine as mean squares
    same = imu_fidelity(m, [m])
    both = ImuFidelity.combine([f, same])
    np.testing.assert_allclose(both.acc_err_rms_m_s2, f.acc_err_rms_m_s2 / np.sqrt(2))
    assert both.frames == 2 * frames
    with pytest.raises(ValueError, match="at least one"):
        imu_fidelity(m, [])
