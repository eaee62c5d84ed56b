import math
from dataclasses import replace

import numpy as np
import pytest

from poseaug_stream.body.rotations import axis_angle_to_matrix, matrix_to_axis_angle
from poseaug_stream.errors import InputError
from poseaug_stream.imu.noise import NoiseConfig, add_imu_noise, noise_preset
from poseaug_stream.data.imu_sequence import ImuSequence
from poseaug_stream.imu.synth import synthesize_imu

from .helpers import waving_motion

ZERO = NoiseConfig.none()


def _static_imu(rng, frames: int, sensors: int = 6, frame: str = "sensor", fps: float = 60.0) -> ImuSequence:
    ori = np.broadcast_to(axis_angle_to_matrix(rng.normal(size=(sensors, 3))), (frames, sensors, 3, 3))
    acc = np.zeros((frames, sensors, 3))
    if frame == "sensor":
        acc = acc + 9.81 * ori[..., 1, :]
    return ImuSequence(ori, acc, fps, frame=frame, gyro_rad_s=np.zeros((frames, sensors, 3)), name="static")


def test_realistic_defaults_are_the_bmi160_values():
    cfg = noise_preset("realistic")
    assert cfg.acc_noise_density == pytest.approx(180e-6 * 9.80665)
    assert cfg.gyro_noise_density == pytest.approx(math.radians(0.007))
    assert cfg.acc_bias_sigma == pytest.approx(0.040 * 9.80665)
    # Per-sample sigma at 60 Hz with a Nyquist bandwidth: 180 ug/sqrt(Hz) * sqrt(30 Hz) = 9.67 mm/s^2.
    assert cfg.white_sigma(cfg.acc_noise_density, 60.0) == pytest.approx(9.669e-3, rel=1e-3)


def test_seeded(rng):
    imu = synthesize_imu(waving_motion(60))
    a, b = add_imu_noise(imu, "realistic", seed=3), add_imu_noise(imu, "realistic", seed=3)
    c = add_imu_noise(imu, "realistic", seed=4)
    np.testing.assert_array_equal(a.acc_m_s2, b.acc_m_s2)
    np.testing.assert_array_equal(a.ori, b.ori)
    np.testing.assert_array_equal(a.gyro_rad_s, b.gyro_rad_s)
    assert np.abs(a.acc_m_s2 - c.acc_m_s2).min() > 0 and np.abs(a.ori - c.ori).max() > 1e-4
    assert np.abs(a.acc_m_s2 - imu.acc_m_s2).max() > 1e-3


def test_none_preset_leaves_data_unchanged():
    imu = synthesize_imu(waving_motion(60))
    out = add_imu_noise(imu, "none", seed=1)
    np.testing.assert_array_equal(out.acc_m_s2, imu.acc_m_s2)
    np.testing.assert_array_equal(out.ori, imu.ori)
    np.testing.assert_array_equal(out.gyro_rad_s, imu.gyro_rad_s)
    assert out.acc_m_s2 is not imu.acc_m_s2


@pytest.mark.parametrize("frame", ["sensor", "global"])
def test_white_noise_sigma_matches_config(rng, frame):
    cfg = replace(ZERO, acc_noise_density=NoiseConfig().acc_noise_density, gyro_noise_density=NoiseConfig().gyro_noise_density)
    imu = _static_imu(rng, 6000, frame=frame)
    noisy = add_imu_noise(imu, cfg, seed=7)
    d_acc = noisy.acc_m_s2 - imu.acc_m_s2
    d_gyro = noisy.gyro_rad_s - imu.gyro_rad_s
    want_acc = cfg.white_sigma(cfg.acc_noise_density, 60.0)
    want_gyro = cfg.white_sigma(cfg.gyro_noise_density, 60.0)
    np.testing.assert_allclose(d_acc.std(axis=0), want_acc, rtol=0.1)
    np.testing.assert_allclose(d_gyro.std(axis=0), want_gyro, rtol=0.1)
    assert np.abs(d_acc.mean(axis=0)).max() < 5 * want_acc / math.sqrt(6000)


def test_bias_is_constant_per_sensor_and_axis(rng):
    cfg = replace(ZERO, acc_bias_sigma=0.4, gyro_bias_sigma=0.05)
    imu = _static_imu(rng, 600)
    d = add_imu_noise(imu, cfg, seed=2).acc_m_s2 - imu.acc_m_s2
    assert np.ptp(d, axis=0).max() < 1e-12  # constant in time
    assert np.abs(d[0]).min() > 0 and len(np.unique(np.round(d[0], 9))) == 18  # differs per sensor/axis
    big = _static_imu(rng, 3, sensors=2000)
    bias = add_imu_noise(big, cfg, seed=2).acc_m_s2[0] - big.acc_m_s2[0]
    assert bias.std() == pytest.approx(0.4, rel=0.05)


def test_bias_random_walk_grows_with_sqrt_time(rng):
    cfg = replace(ZERO, acc_bias_walk=0.01)
    imu = _static_imu(rng, 601, sensors=1000)
    d = add_imu_noise(imu, cfg, seed=5).acc_m_s2 - imu.acc_m_s2
    assert np.abs(d[0]).max() == 0.0
    assert d[-1].std() == pytest.approx(0.01 * math.sqrt(600 / 60.0), rel=0.1)


def test_orientation_noise_and_heading_drift(rng):
    imu = _static_imu(rng, 300, sensors=300, frame="global")
    jit = add_imu_noise(imu, replace(ZERO, ori_noise_sigma_rad=math.radians(0.5)), seed=1)
    err = matrix_to_axis_angle(np.swapaxes(imu.ori, -1, -2) @ jit.ori)  # sensor-frame error rotation
    assert err.std() == pytest.approx(math.radians(0.5), rel=0.05)
    drift = add_imu_noise(imu, replace(ZERO, heading_drift_sigma_rad_s=math.radians(1.0)), seed=1)
    glob_err = matrix_to_axis_angle(drift.ori @ np.swapaxes(imu.ori, -1, -2))  # global-frame error rotation
    assert np.abs(glob_err[..., [0, 2]]).max() < 1e-9  # yaw only, about global Y
    t = np.arange(300) / 60.0
    rates = glob_err[-1, :, 1] / t[-1]
    np.testing.assert_allclose(glob_err[..., 1], t[:, None] * rates, atol=1e-9)  # a constant rate per sensor
    assert rates.std() == pytest.approx(math.radians(1.0), rel=0.15)
    # Yaw about the gravity axis leaves gravity where it was: free acceleration stays zero.
    assert np.abs(drift.acc_m_s2).max() < 1e-9


def test_global_frame_uses_the_noisy_orientation(rng):
    """Tilt error leaks gravity into global free acceleration, as in a real pipeline."""
    imu = _static_imu(rng, 200, frame="global")
    noisy = add_imu_noise(imu, replace(ZERO, ori_noise_sigma_rad=math.radians(2.0)), seed=4)
    up = np.array([0.0, 9.81, 0.0])
    want = np.einsum("tsij,tskj,k->tsi", noisy.ori, imu.ori, up) - up  # R_noisy R_true^T (-g) + g
    np.testing.assert_allclose(noisy.acc_m_s2, want, atol=1e-9)
    assert np.abs(noisy.acc_m_s2).max() > 0.2


def test_config_validation():
    with pytest.raises(ValueError):
        NoiseConfig(acc_noise_density=-1.0)
    with pytest.raises(ValueError):
        NoiseConfig(gyro_bias_sigma=float("nan"))
    with pytest.raises(ValueError):
        NoiseConfig(bandwidth_fraction=0.8)
    with pytest.raises(InputError):
        noise_preset("loud")
    with pytest.raises(InputError, match="seed"):
        add_imu_noise(_static_imu(np.random.default_rng(0), 3), "realistic", seed=-1)
