"""A seeded sensor-noise model for virtual IMUs, with defaults from a consumer IMU datasheet.

Accelerometer and gyroscope: white noise, a constant bias per sensor and axis, and a bias random
walk, all in the sensor frame (where a real sensor adds them). Orientation (the output of the
sensor's fusion filter): a small random rotation per sample and a heading drift about global Y
(yaw is unobservable from gravity, so it is what drifts). For ``frame="global"`` data the
accelerometer noise is added to the specific force and converted back with the *noisy*
orientation, as a real pipeline would, so orientation error leaks gravity into the free
acceleration.

Defaults ("realistic"): Bosch Sensortec BMI160 data sheet (BST-BMI160-DS000, typical values,
normal mode), an uncalibrated part. White-noise density ``D`` becomes a per-sample sigma
``D * sqrt(B)`` with ``B = bandwidth_fraction * fps`` the noise bandwidth (the BMI160 digital
filter in normal mode passes up to about ODR/2); a random-walk density ``K`` becomes a per-step
sigma ``K * sqrt(1 / fps)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np

from poseaug_stream.body.rotations import axis_angle_to_matrix
from poseaug_stream.errors import InputError
from poseaug_stream.imu.frames import (
    global_free_acc_to_sensor_specific_force,
    sensor_specific_force_to_global_free_acc,
)
from poseaug_stream.data.imu_sequence import ImuSequence
from poseaug_stream.units import STANDARD_GRAVITY_M_S2  # datasheets quote mg and ug in standard gravity

_DEG = math.pi / 180.0

# Temperature of a body-worn sensor wanders as it warms up and the wearer moves; we model it as
# a random walk of 1 K per minute (sqrt(60 s)). The BMI160 data sheet has no bias-instability
# figure, so the bias random walk is its temperature coefficient times this temperature walk.
_TEMP_WALK_K_PER_SQRT_S = 1.0 / math.sqrt(60.0)


@dataclass(frozen=True)
class NoiseConfig:
    """IMU noise parameters (SI units, densities one-sided). Defaults = "realistic".

    Attributes:
        acc_noise_density: accelerometer white noise, m/s^2/sqrt(Hz).
        acc_bias_sigma: std of the constant accelerometer bias per sensor and axis, m/s^2.
        acc_bias_walk: accelerometer bias random walk, m/s^2/sqrt(s).
        gyro_noise_density: gyroscope white noise, rad/s/sqrt(Hz).
        gyro_bias_sigma: std of the constant gyroscope bias, rad/s.
        gyro_bias_walk: gyroscope bias random walk, rad/s/sqrt(s).
        ori_noise_sigma_rad: std per axis of the random rotation added to each orientation sample.
        heading_drift_sigma_rad_s: std of each sensor's constant yaw drift rate, rad/s.
        heading_walk_rad_sqrt_s: yaw random walk, rad/sqrt(s).
        bandwidth_fraction: noise bandwidth as a fraction of the sample rate.
    """

    # BMI160 accelerometer output noise density: 180 ug/sqrt(Hz) typ.
    acc_noise_density: float = 180e-6 * STANDARD_GRAVITY_M_S2
    # BMI160 zero-g offset: +-40 mg typ (taken as 1 sigma of the per-part offset).
    acc_bias_sigma: float = 40e-3 * STANDARD_GRAVITY_M_S2
    # BMI160 zero-g offset temperature drift: +-1 mg/K typ, times the temperature walk above.
    acc_bias_walk: float = 1e-3 * STANDARD_GRAVITY_M_S2 * _TEMP_WALK_K_PER_SQRT_S
    # BMI160 gyroscope output noise density: 0.007 deg/s/sqrt(Hz) typ.
    gyro_noise_density: float = 0.007 * _DEG
    # BMI160 zero-rate offset: +-3 deg/s typ (+-10 deg/s max), 1 sigma as above.
    gyro_bias_sigma: float = 3.0 * _DEG
    # BMI160 zero-rate offset temperature drift: +-0.05 deg/s/K typ, times the temperature walk.
    gyro_bias_walk: float = 0.05 * _DEG * _TEMP_WALK_K_PER_SQRT_S
    # The BMI160 has no fusion; the orientations TransPose is trained for come from Xsens MTw
    # (DIP-IMU), specified at 0.5 deg RMS static roll/pitch; we use that jitter per axis.
    ori_noise_sigma_rad: float = 0.5 * _DEG
    # Heading: Xsens MTw specifies 1 deg RMS heading with a clean magnetic field. A 0.5 deg/min
    # drift-rate spread plus a 0.1 deg/sqrt(s) walk reach about 1 deg after 100 s.
    heading_drift_sigma_rad_s: float = 0.5 * _DEG / 60.0
    heading_walk_rad_sqrt_s: float = 0.1 * _DEG
    # Noise bandwidth up to Nyquist (BMI160 normal-mode filter ~ODR/2).
    bandwidth_fraction: float = 0.5

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"NoiseConfig.{f.name} must be a finite number >= 0, got {v!r}")
        if self.bandwidth_fraction > 0.5:
            raise ValueError(f"NoiseConfig.bandwidth_fraction must be <= 0.5 (Nyquist), got {self.bandwidth_fraction}")

    @classmethod
    def none(cls) -> "NoiseConfig":
        """No noise at all (``bandwidth_fraction`` kept; it only scales zero densities)."""
        return cls(**{f.name: 0.0 for f in fields(cls) if f.name != "bandwidth_fraction"})

    @property
    def is_zero(self) -> bool:
        return all(getattr(self, f.name) == 0.0 for f in fields(self) if f.name != "bandwidth_fraction")

    def white_sigma(self, density: float, fps: float) -> float:
        """Per-sample standard deviation of white noise of ``density`` (units/sqrt(Hz)) at ``fps``."""
        return density * math.sqrt(self.bandwidth_fraction * fps)


NOISE_PRESETS = ("none", "realistic")


def noise_preset(name: str) -> NoiseConfig:
    """The :class:`NoiseConfig` of a preset name: "none" or "realistic" (BMI160 defaults)."""
    if name == "none":
        return NoiseConfig.none()
    if name == "realistic":
        return NoiseConfig()
    raise InputError(None, "noise", f"must be one of {NOISE_PRESETS}, got {name!r}")


def _yaw_matrices(yaw_rad: np.ndarray) -> np.ndarray:
    """(...) angles -> (..., 3, 3) rotations about global +Y."""
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    out = np.zeros(yaw_rad.shape + (3, 3))
    out[..., 0, 0], out[..., 0, 2] = c, s
    out[..., 1, 1] = 1.0
    out[..., 2, 0], out[..., 2, 2] = -s, c
    return out


def _walk(rng: np.random.Generator, shape: tuple[int, ...], step_sigma: float) -> np.ndarray:
    """Random walk along axis 0 starting at 0, with N(0, step_sigma^2) steps."""
    steps = rng.standard_normal(shape) * step_sigma
    steps[0] = 0.0
    return np.cumsum(steps, axis=0)


def _sensor_noise(rng, shape, fps, density, bias_sigma, walk, cfg: NoiseConfig) -> np.ndarray:
    """(T, S, 3) white + constant bias + bias random walk."""
    white = rng.standard_normal(shape) * cfg.white_sigma(density, fps)
    bias = rng.standard_normal((1,) + shape[1:]) * bias_sigma
    return white + bias + _walk(rng, shape, walk / math.sqrt(fps))


def add_imu_noise(imu: ImuSequence, config: NoiseConfig | str = "realistic", seed: int = 0) -> ImuSequence:
    """A noisy copy of ``imu`` (same shapes, frame and rate); the same seed gives the same noise.

    Accelerometer noise is added to the sensor-frame specific force (``frame="global"`` data is
    converted there with the true orientation and back with the noisy one); gyroscope noise to
    ``gyro_rad_s`` when present; orientation noise as ``R_yaw(psi_t) @ R @ exp(jitter_t)`` with
    ``psi_t = rate * t + walk_t`` per sensor. Random walks use uniform steps of ``1 / fps``.
    """
    cfg = noise_preset(config) if isinstance(config, str) else config
    if not isinstance(cfg, NoiseConfig):
        raise TypeError(f"config must be a NoiseConfig or a preset name, got {type(config).__name__}")
    if int(seed) != seed or seed < 0:
        raise InputError(imu.name or None, "seed", f"must be an integer >= 0, got {seed!r}")
    if cfg.is_zero:
        return replace(imu, ori=imu.ori.copy(), acc_m_s2=imu.acc_m_s2.copy(),
                       gyro_rad_s=None if imu.gyro_rad_s is None else imu.gyro_rad_s.copy())
    rng = np.random.default_rng(int(seed))
    t, s = imu.num_frames, imu.num_sensors
    fps = imu.fps
    # Draw every term in a fixed order, whatever is zero, so one term's setting does not
    # reshuffle another's noise for the same seed.
    acc_noise = _sensor_noise(rng, (t, s, 3), fps, cfg.acc_noise_density, cfg.acc_bias_sigma, cfg.acc_bias_walk, cfg)
    gyro_noise = _sensor_noise(rng, (t, s, 3), fps, cfg.gyro_noise_density, cfg.gyro_bias_sigma, cfg.gyro_bias_walk, cfg)
    jitter = rng.standard_normal((t, s, 3)) * cfg.ori_noise_sigma_rad
    yaw_rate = rng.standard_normal(s) * cfg.heading_drift_sigma_rad_s
    yaw = np.arange(t)[:, None] / fps * yaw_rate + _walk(rng, (t, s), cfg.heading_walk_rad_sqrt_s / math.sqrt(fps))

    ori = _yaw_matrices(yaw) @ imu.ori @ axis_angle_to_matrix(jitter)
    if imu.frame == "sensor":
        acc = imu.acc_m_s2 + acc_noise
    else:
        f = global_free_acc_to_sensor_specific_force(imu.acc_m_s2, imu.ori) + acc_noise
        acc = sensor_specific_force_to_global_free_acc(f, ori)
    gyro = None if imu.gyro_rad_s is None else imu.gyro_rad_s + gyro_noise
    return replace(imu, ori=ori, acc_m_s2=acc, gyro_rad_s=gyro, source=f"{imu.source}+noise(seed={int(seed)})")
