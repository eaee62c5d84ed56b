"""Synthetic capture sessions with known ground truth: calibration, then motion, as a device sends it.

A session is what a wearable streams when someone puts it on: (1) the reference sensor held on
the body axes (the person standing), (2) a T-pose, (3) the motion clips. The sensors are
strapped on with known ``mounting`` rotations (``R_sensor = R_joint @ R_mount``,
:func:`~poseaug_stream.imu.synth.synthesize_imu`) and report orientation in an inertial frame
``I`` turned from the body frame by ``r_ig`` (the person does not face magnetic north), plus
the realistic noise model. Knowing all of it, a session gives what calibration must recover
(``r_sb = mount^T`` per sensor, ``r_gi = r_ig^T``) and what a perfectly calibrated pipeline would
feed the model (:attr:`Session.ideal_bone_ori`, :attr:`Session.ideal_acc_global`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from poseaug_stream.body.rotations import axis_angle_to_matrix
from poseaug_stream.data.motion import MotionSequence
from poseaug_stream.imu.frames import sensor_specific_force_to_global_free_acc
from poseaug_stream.imu.noise import NoiseConfig, add_imu_noise
from poseaug_stream.data.imu_sequence import ImuSequence
from poseaug_stream.imu.synth import synthesize_imu
from poseaug_stream.stream.calibration import gravity_specific_force


@dataclass
class Session:
    """A synthetic session (see the module docstring).

    Attributes:
        imu: what the device sends: ``frame="sensor"``, ``ori`` = ``R_IS`` (T, 6, 3, 3).
        segments: (name, start, stop) frame ranges: "align", "tpose", then one per clip.
        truth_local: (T, 24, 3, 3) true local rotations (the standing pose during "align").
        mounting: (6, 3, 3) sensor-to-joint rotations; r_ig: (3, 3) body-to-inertial rotation.
        ideal_bone_ori: (T, 6, 3, 3) the noisy sensors with the true calibration applied, in G;
        ideal_acc_global: (T, 6, 3) their global free accelerations.
    """

    imu: ImuSequence
    segments: list[tuple[str, int, int]]
    truth_local: np.ndarray
    truth_trans: np.ndarray
    mounting: np.ndarray
    r_ig: np.ndarray
    ideal_bone_ori: np.ndarray
    ideal_acc_global: np.ndarray

    def segment(self, name: str) -> tuple[int, int]:
        for n, a, b in self.segments:
            if n == name:
                return a, b
        raise KeyError(name)

    @property
    def true_r_sb(self) -> np.ndarray:
        return np.swapaxes(self.mounting, -1, -2)


def random_mounting(seed: int = 0, max_deg: float = 40.0, n: int = 6) -> np.ndarray:
    """(n, 3, 3) random sensor-to-joint rotations, each by up to ``max_deg`` about a random axis."""
    rng = np.random.default_rng(seed)
    axes = rng.normal(size=(n, 3))
    axes /= np.linalg.norm(axes, axis=-1, keepdims=True)
    return axis_angle_to_matrix(axes * np.radians(rng.uniform(0.3 * max_deg, max_deg, (n, 1))))


def inertial_frame(heading_deg: float = 0.0, up: str = "y") -> np.ndarray:
    """(3, 3) ``R_IG``: G turned by ``heading_deg`` about up, then written in an inertial frame
    whose up axis is ``up`` ("y", or "z" as ENU-style sensor fusion reports it)."""
    a = np.radians(heading_deg)
    yaw = np.array([[np.cos(a), 0.0, np.sin(a)], [0.0, 1.0, 0.0], [-np.sin(a), 0.0, np.cos(a)]])
    if up == "y":
        return yaw
    if up == "z":
        # G (x left, y up, z forward) -> I (x, y, z up): G's y becomes I's z, G's z becomes I's -y
        y_to_z = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
        return y_to_z @ yaw
    raise ValueError(f"up must be 'y' or 'z', got {up!r}")


def capture_session(clips: list[MotionSequence], mounting: np.ndarray, r_ig: np.ndarray, *,
                    align_s: float = 7.0, tpose_s: float = 7.0, noise: NoiseConfig | str = "realistic",
                    seed: int = 0, tremor_deg: float = 0.2, reference: int = 0) -> Session:
    """Align + T-pose + ``clips`` as one stream at the clips' rate (see the module docstring).

    During "align" the reference sensor is held with its axes on G's (plus a hand tremor of
    ``tremor_deg`` RMS), the others are on a standing body.
    """
    from poseaug_stream.data.procedural import generate_motion

    fps = clips[0].fps if clips else 60.0
    stand = generate_motion("stand", seconds=align_s, seed=seed, fps=fps)
    tpose = generate_motion("tpose", seconds=tpose_s, seed=seed, fps=fps)
    parts = [("align", stand), ("tpose", tpose)] + [(c.name or f"clip{i}", c) for i, c in enumerate(clips)]
    imus = [synthesize_imu(m, frame="sensor", mounting=mounting) for _, m in parts]
    # the held reference sensor: S = G up to tremor, at rest
    n_align = stand.num_frames
    rng = np.random.default_rng(seed + 7)
    tremor = axis_angle_to_matrix(rng.normal(0.0, np.radians(tremor_deg) / np.sqrt(3), (n_align, 3)))
    align = imus[0]
    align.ori[:, reference] = tremor
    align.acc_m_s2[:, reference] = gravity_specific_force(tremor)
    if align.gyro_rad_s is not None:
        align.gyro_rad_s[:, reference] = 0.0
    ori = np.concatenate([i.ori for i in imus])
    acc = np.concatenate([i.acc_m_s2 for i in imus])
    gyro = np.concatenate([i.gyro_rad_s for i in imus])
    clean = ImuSequence(ori=ori, acc_m_s2=acc, fps=fps, frame="sensor", sites=imus[0].sites, name="session",
                        source="synthetic session", gyro_rad_s=gyro)
    noisy = add_imu_noise(clean, noise, seed=seed)
    r_gs = noisy.ori
    sent = ImuSequence(ori=np.asarray(r_ig) @ r_gs, acc_m_s2=noisy.acc_m_s2, fps=fps, frame="sensor",
                       sites=noisy.sites, name="session", source=noisy.source, gyro_rad_s=noisy.gyro_rad_s)
    segments, start = [], 0
    for (name, m) in parts:
        segments.append((name, start, start + m.num_frames))
        start += m.num_frames
    truth = np.concatenate([m.rotations for _, m in parts])
    trans = np.concatenate([m.trans_m for _, m in parts])
    ideal_bone = r_gs @ np.swapaxes(mounting, -1, -2)
    ideal_acc = sensor_specific_force_to_global_free_acc(noisy.acc_m_s2, r_gs)
    return Session(sent, segments, truth, trans, np.asarray(mounting), np.asarray(r_ig), ideal_bone, ideal_acc)
