"""The 72-value network input of TransPose (Yi et al. 2021), in numpy and in torch.

Same numbers as TransPose's ``normalize_and_concat``: six sensors in site order with the root
(pelvis) last; accelerations of the five non-root sensors minus the root's, then the root's,
all in the root sensor frame (``R_root^T a``; TransPose writes it as row vectors times
``R_root``) and divided by ``acc_scale`` (30); orientations of the five non-root sensors
relative to the root (``R_root^T R_i``), then the root's global orientation. Layout per frame:
18 acceleration values (6 x xyz), then 54 rotation values (6 x 3x3 row-major). Input
accelerations are global free accelerations in m/s^2.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from poseaug_stream.errors import InputError
from poseaug_stream.imu.frames import sensor_specific_force_to_global_free_acc
from poseaug_stream.data.imu_sequence import ImuSequence
from poseaug_stream.imu.sites import site_names

if TYPE_CHECKING:
    import torch

# TransPose's acc_scale: keeps typical free accelerations (tens of m/s^2) around unit range.
ACC_SCALE = 30.0
NUM_SENSORS = 6
INPUT_SIZE = NUM_SENSORS * 3 + NUM_SENSORS * 9  # 72


def _check_shapes(ori_shape, acc_shape) -> None:
    if tuple(ori_shape[-3:]) != (NUM_SENSORS, 3, 3) or tuple(acc_shape[-2:]) != (NUM_SENSORS, 3) \
            or tuple(ori_shape[:-3]) != tuple(acc_shape[:-2]):
        raise ValueError(f"expected ori (..., 6, 3, 3) and acc (..., 6, 3), got {tuple(ori_shape)} and {tuple(acc_shape)}")


def transpose_input(ori: np.ndarray, acc_global_m_s2: np.ndarray, acc_scale: float = ACC_SCALE) -> np.ndarray:
    """(..., 6, 3, 3) sensor-to-global rotations and (..., 6, 3) global free accelerations
    (m/s^2), root sensor last -> (..., 72) TransPose input (see the module docstring)."""
    ori, acc = np.asarray(ori), np.asarray(acc_global_m_s2)
    _check_shapes(ori.shape, acc.shape)
    batch = ori.shape[:-3]
    # Written into one preallocated output with matmuls (no concatenate / einsum): the live loop
    # calls this once per frame, where each extra numpy call is a few microseconds.
    out = np.empty(batch + (INPUT_SIZE,), dtype=np.result_type(ori, acc, np.float32))
    root = ori[..., -1, :, :]  # (..., 3, 3)
    root_t = np.swapaxes(root, -1, -2)
    rel_acc = acc.copy()
    rel_acc[..., :-1, :] -= acc[..., -1:, :]
    # R_root^T a for every sensor, as row vectors: a^T R_root
    out[..., :18] = (rel_acc @ root).reshape(batch + (18,))
    out[..., :18] /= acc_scale
    out[..., 18:63] = (root_t[..., None, :, :] @ ori[..., :-1, :, :]).reshape(batch + (45,))
    out[..., 63:] = root.reshape(batch + (9,))
    return out


def transpose_input_torch(ori: "torch.Tensor", acc_global_m_s2: "torch.Tensor", acc_scale: float = ACC_SCALE) -> "torch.Tensor":
    """The torch form of :func:`transpose_input` (same shapes and numbers), differentiable and
    ONNX-exportable (only matmul, cat, reshape)."""
    import torch

    _check_shapes(ori.shape, acc_global_m_s2.shape)
    acc = acc_global_m_s2
    root = ori[..., -1, :, :]
    rel_acc = torch.cat([acc[..., :-1, :] - acc[..., -1:, :], acc[..., -1:, :]], dim=-2)
    acc_root = (rel_acc @ root) / acc_scale  # row vectors times R_root = R_root^T a
    rel_ori = torch.cat([root.transpose(-1, -2).unsqueeze(-3) @ ori[..., :-1, :, :], ori[..., -1:, :, :]], dim=-3)
    # flatten rather than reshape to a Python shape, so ONNX export keeps the batch dims dynamic
    return torch.cat([acc_root.flatten(-2), rel_ori.flatten(-3)], dim=-1)


def plausible_transpose_input(frames: int, seed: int = 0) -> np.ndarray:
    """(frames, 72) float32 TransPose input of six sensors turning smoothly and accelerating
    mildly: a cheap stand-in stream for parity checks and timing (no motion behind it)."""
    from poseaug_stream.body.rotations import axis_angle_to_matrix

    rng = np.random.default_rng(seed)
    t = np.arange(frames)[:, None, None] / 60.0
    aa = rng.normal(0, 0.6, (1, 6, 3)) * np.sin(2 * np.pi * rng.uniform(0.3, 1.5, (1, 6, 1)) * t + rng.uniform(0, 6, (1, 6, 1)))
    acc = rng.normal(0, 3.0, (1, 6, 3)) * np.cos(2 * np.pi * rng.uniform(0.5, 2.0, (1, 6, 1)) * t)
    return transpose_input(axis_angle_to_matrix(aa), acc).astype(np.float32)


def imu_transpose_input(imu: ImuSequence, acc_scale: float = ACC_SCALE) -> np.ndarray:
    """(T, 72) TransPose input of an :class:`ImuSequence` in our site order (sensor-frame
    specific force is converted to global free acceleration first)."""
    expected = site_names()
    if imu.sites and imu.sites != expected:
        raise InputError(imu.name or None, "sites", f"must be {expected} for TransPose, got {imu.sites}")
    if imu.num_sensors != NUM_SENSORS:
        raise InputError(imu.name or None, "ori", f"TransPose needs {NUM_SENSORS} sensors, got {imu.num_sensors}")
    acc = imu.acc_m_s2
    if imu.frame == "sensor":
        acc = sensor_specific_force_to_global_free_acc(acc, imu.ori)
    return transpose_input(imu.ori, acc, acc_scale)
