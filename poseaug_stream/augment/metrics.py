"""Fidelity/diversity of augmented motion and a jitter metric (numpy, all 24 SMPL joints).

Definitions (the paper's, made precise here). For a ground-truth clip with global joint
positions ``p_tj`` and rotations ``R_tj`` and its ``K`` augmented copies ``p^k_tj``, ``R^k_tj``:

* ``e_pos`` (cm): mean over copies, frames and joints of ``|p^k_tj - p_tj|``.
* ``e_rot`` (deg): mean over copies, frames and joints of the angle of ``R_tj^T R^k_tj``.
* ``d_pos`` (cm): mean over frames and joints of the sample standard deviation (``K - 1`` in
  the denominator) of the copies' 3-D positions: ``sqrt(sum_k |p^k - mean_k p^k|^2 / (K - 1))``.
* ``d_rot`` (deg): the same with the angle between each copy and the copies' chordal mean
  rotation (the nearest rotation to the mean matrix).

Rotations are global joint orientations (what an IMU on the segment would see). A dataset's
value is the frame-weighted mean over its clips (:meth:`FidelityDiversity.combine`).

What TransPose learns from is the copies' virtual IMU, where small position errors become large
acceleration errors (a second derivative): :func:`imu_fidelity` compares a copy's synthesized
IMU with its source's, sensor by sensor (RMS of the free acceleration, of the acceleration
difference, and the mean orientation difference).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from poseaug_stream.body.rotations import angle_between, orthonormalize
from poseaug_stream.data.motion import MotionSequence


@dataclass(frozen=True)
class FidelityDiversity:
    e_pos_cm: float
    d_pos_cm: float
    e_rot_deg: float
    d_rot_deg: float
    frames: int  # ground-truth frames the means are taken over

    def as_dict(self) -> dict[str, float]:
        return {"e_pos_cm": self.e_pos_cm, "d_pos_cm": self.d_pos_cm, "e_rot_deg": self.e_rot_deg,
                "d_rot_deg": self.d_rot_deg, "frames": self.frames}

    @staticmethod
    def combine(items: list["FidelityDiversity"]) -> "FidelityDiversity":
        """Frame-weighted mean of per-clip values."""
        n = sum(i.frames for i in items)
        if n == 0:
            nan = float("nan")
            return FidelityDiversity(nan, nan, nan, nan, 0)
        avg = lambda f: float(sum(getattr(i, f) * i.frames for i in items) / n)  # noqa: E731
        return FidelityDiversity(avg("e_pos_cm"), avg("d_pos_cm"), avg("e_rot_deg"), avg("d_rot_deg"), n)


def fidelity_diversity_arrays(gt_pos: np.ndarray, gt_rot: np.ndarray, aug_pos: np.ndarray,
                              aug_rot: np.ndarray) -> FidelityDiversity:
    """gt (T, J, 3) / (T, J, 3, 3) and copies (K, T, J, 3) / (K, T, J, 3, 3), metres -> metrics."""
    k = aug_pos.shape[0]
    if aug_pos.shape[1:] != gt_pos.shape or aug_rot.shape[1:] != gt_rot.shape:
        raise ValueError(f"copies {aug_pos.shape}/{aug_rot.shape} do not match gt {gt_pos.shape}/{gt_rot.shape}")
    e_pos = np.linalg.norm(aug_pos - gt_pos[None], axis=-1).mean() * 100.0
    e_rot = np.degrees(angle_between(gt_rot[None], aug_rot)).mean()
    if k < 2:
        d_pos = d_rot = 0.0
    else:
        dev = aug_pos - aug_pos.mean(0, keepdims=True)
        d_pos = np.sqrt((dev ** 2).sum(-1).sum(0) / (k - 1)).mean() * 100.0
        mean_rot = orthonormalize(aug_rot.mean(0))
        ang = angle_between(mean_rot[None], aug_rot)
        d_rot = np.degrees(np.sqrt((ang ** 2).sum(0) / (k - 1))).mean()
    return FidelityDiversity(float(e_pos), float(d_pos), float(e_rot), float(d_rot), int(gt_pos.shape[0]))


def fidelity_diversity(original: MotionSequence, copies: list[MotionSequence]) -> FidelityDiversity:
    """Metrics of one clip and its augmented copies (same length, same body)."""
    if not copies:
        raise ValueError("need at least one augmented copy")
    gt_rot, gt_pos = original.forward_kinematics()
    fk = [c.forward_kinematics() for c in copies]
    return fidelity_diversity_arrays(gt_pos, gt_rot, np.stack([p for _, p in fk]), np.stack([r for r, _ in fk]))


@dataclass(frozen=True)
class ImuFidelity:
    """Per-sensor (S,) means over copies and frames: ``acc_rms_source_m_s2`` / ``acc_rms_copy_m_s2``
    (RMS magnitude of the global free acceleration), ``acc_err_rms_m_s2`` (RMS magnitude of copy
    minus source), ``ori_err_deg`` (mean angle between the sensor orientations)."""

    acc_rms_source_m_s2: np.ndarray
    acc_rms_copy_m_s2: np.ndarray
    acc_err_rms_m_s2: np.ndarray
    ori_err_deg: np.ndarray
    frames: int

    @property
    def acc_err_rel(self) -> float:
        """Acceleration error relative to the source signal, over all sensors: sqrt(sum err^2 / sum src^2)."""
        src = float((self.acc_rms_source_m_s2 ** 2).sum())
        return float(np.sqrt((self.acc_err_rms_m_s2 ** 2).sum() / src)) if src > 0 else float("nan")

    def as_dict(self) -> dict[str, object]:
        return {"acc_rms_source_m_s2": self.acc_rms_source_m_s2.round(4).tolist(),
                "acc_rms_copy_m_s2": self.acc_rms_copy_m_s2.round(4).tolist(),
                "acc_err_rms_m_s2": self.acc_err_rms_m_s2.round(4).tolist(),
                "ori_err_deg": self.ori_err_deg.round(4).tolist(), "acc_err_rel": self.acc_err_rel,
                "frames": self.frames}

    @staticmethod
    def combine(items: list["ImuFidelity"]) -> "ImuFidelity":
        """Frame-weighted means of per-clip values (RMS values combined as mean squares)."""
        n = sum(i.frames for i in items)
        if n == 0:
            raise ValueError("no frames to combine")
        w = [i.frames / n for i in items]
        rms = lambda f: np.sqrt(sum(wi * getattr(i, f) ** 2 for wi, i in zip(w, items)))  # noqa: E731
        ori = sum(wi * i.ori_err_deg for wi, i in zip(w, items))
        return ImuFidelity(rms("acc_rms_source_m_s2"), rms("acc_rms_copy_m_s2"), rms("acc_err_rms_m_s2"), ori, n)


def imu_fidelity(original: MotionSequence, copies: list[MotionSequence]) -> ImuFidelity:
    """:class:`ImuFidelity` of ``copies`` of ``original``: the same virtual IMU synthesis (global
    free acceleration, the default sites and smoothing) on each, compared frame by frame."""
    from poseaug_stream.imu.synth import synthesize_imu

    if not copies:
        raise ValueError("need at least one augmented copy")
    src = synthesize_imu(original)
    src_sq = (src.acc_m_s2 ** 2).sum(-1).mean(0)
    copy_sq, err_sq, ori = 0.0, 0.0, 0.0
    for c in copies:
        imu = synthesize_imu(c)
        if imu.acc_m_s2.shape != src.acc_m_s2.shape:
            raise ValueError(f"copy {c.name}: IMU {imu.acc_m_s2.shape} does not match the original's {src.acc_m_s2.shape}")
        copy_sq = copy_sq + (imu.acc_m_s2 ** 2).sum(-1).mean(0)
        err_sq = err_sq + ((imu.acc_m_s2 - src.acc_m_s2) ** 2).sum(-1).mean(0)
        ori = ori + np.degrees(angle_between(src.ori, imu.ori)).mean(0)
    k = len(copies)
    return ImuFidelity(np.sqrt(src_sq), np.sqrt(copy_sq / k), np.sqrt(err_sq / k), ori / k, int(src.acc_m_s2.shape[0]))


def jitter(joints_m: np.ndarray, fps: float) -> float:
    """Mean magnitude of the third time derivative of joint positions (..., T, J, 3), in 100 m/s^3.

    Finite differences of order 3 at the frame rate; 0 for clips shorter than 4 frames.
    """
    joints_m = np.asarray(joints_m, dtype=np.float64)
    if joints_m.shape[-3] < 4:
        return 0.0
    d3 = np.diff(joints_m, n=3, axis=-3) * fps ** 3
    return float(np.linalg.norm(d3, axis=-1).mean() / 100.0)
