"""Resample motions and IMU recordings to another frame rate (120 -> 60 Hz is the common case).

Rotations are interpolated along the geodesic (slerp): ``R(a) = R0 @ exp(a * log(R0^T R1))``,
which takes the shorter arc and returns ``R0`` bit-for-bit at ``a = 0``, so frames that fall on a
source sample are copied exactly (120 -> 60 Hz equals taking every other frame). Translations,
accelerations and float extras are interpolated linearly; bool/int extras take the nearest
sample. The output grid starts at the first sample and never extrapolates: it has
``floor((T - 1) * fps / fps_src) + 1`` frames, so the duration changes by less than one output
frame. No anti-alias filter is applied (none of the reference pipelines does).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from poseaug_stream.body.rotations import axis_angle_to_matrix, matrix_to_axis_angle
from poseaug_stream.data.motion import MotionSequence
from poseaug_stream.errors import InputError
from poseaug_stream.data.imu_sequence import ImuSequence


def _check_fps(fps: float, source: str) -> float:
    if not (np.isfinite(fps) and fps > 0):
        raise InputError(source, "fps", f"target rate must be a positive number, got {fps}")
    return float(fps)


def resample_times(num_frames: int, fps_src: float, fps: float) -> np.ndarray:
    """(N,) target sample positions in source-frame units (float), on a uniform grid at ``fps``."""
    if num_frames <= 1:
        return np.zeros(min(num_frames, 1))
    ratio = fps_src / fps
    # small tolerance so that e.g. 239 * 0.5 is not lost to rounding below an integer
    n = int(np.floor((num_frames - 1) / ratio + 1e-9)) + 1
    return np.minimum(np.arange(n) * ratio, num_frames - 1)


def _bracket(pos: np.ndarray, num_frames: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Left index, right index and fraction in [0, 1) of each position."""
    i0 = np.clip(np.floor(pos + 1e-9).astype(np.int64), 0, max(num_frames - 1, 0))
    a = np.clip(pos - i0, 0.0, 1.0)
    a[np.abs(a) < 1e-9] = 0.0  # positions that hit a sample copy it exactly
    i1 = np.minimum(i0 + 1, num_frames - 1)
    return i0, i1, a


def slerp_matrices(r0: np.ndarray, r1: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Geodesic interpolation of rotation matrices (..., 3, 3) with fractions ``a`` broadcast to (...)."""
    rel = np.swapaxes(r0, -1, -2) @ r1
    step = axis_angle_to_matrix(matrix_to_axis_angle(rel) * np.asarray(a, dtype=np.float64)[..., None])
    return r0 @ step


def lerp(x: np.ndarray, i0: np.ndarray, i1: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Linear interpolation along axis 0 between rows ``i0`` and ``i1`` (exact where ``a == 0``)."""
    x0, x1 = x[i0], x[i1]
    w = a.reshape((-1,) + (1,) * (x.ndim - 1))
    return np.where(w == 0.0, x0, x0 + w * (x1 - x0))


def _resample_rotations(rot: np.ndarray, i0: np.ndarray, i1: np.ndarray, a: np.ndarray) -> np.ndarray:
    """(T, J, 3, 3) -> (N, J, 3, 3); frames with ``a == 0`` are copied, the rest slerped."""
    out = rot[i0].copy()
    mid = a > 0
    if mid.any():
        am = np.broadcast_to(a[mid][:, None], (int(mid.sum()), rot.shape[1]))
        out[mid] = slerp_matrices(rot[i0[mid]], rot[i1[mid]], am)
    return out


def _resample_extra(v: np.ndarray, num_frames: int, i0, i1, a, pos) -> np.ndarray:
    if v.ndim == 0 or v.shape[0] != num_frames:
        return v  # not per-frame: keep as it is
    if np.issubdtype(v.dtype, np.floating) or np.issubdtype(v.dtype, np.complexfloating):
        return lerp(v, i0, i1, a)
    nearest = np.clip(np.floor(pos + 0.5).astype(np.int64), 0, num_frames - 1)  # bool, int, str: no blending
    return v[nearest]


def resample_motion(motion: MotionSequence, fps: float) -> MotionSequence:
    """``motion`` at ``fps`` Hz: slerp of every joint's local rotation, linear ``trans_m``.

    Per-frame extras (first axis = frames) follow: floats linearly, bool/int by the nearest frame.
    Frames that land on source samples are copied exactly. Raises :class:`InputError` for a bad rate.
    """
    fps = _check_fps(fps, motion.name or "MotionSequence")
    pos = resample_times(motion.num_frames, motion.fps, fps)
    i0, i1, a = _bracket(pos, motion.num_frames)
    extras = {k: _resample_extra(np.asarray(v), motion.num_frames, i0, i1, a, pos) for k, v in motion.extras.items()}
    return replace(
        motion, rotations=_resample_rotations(motion.rotations, i0, i1, a),
        trans_m=lerp(motion.trans_m, i0, i1, a), fps=fps, extras=extras,
    )


def resample_imu(imu: ImuSequence, fps: float) -> ImuSequence:
    """``imu`` at ``fps`` Hz: slerp of sensor orientations, linear acceleration and gyro.

    With ``timestamps_s`` the source samples are placed at those times (non-uniform input is
    regridded) and the result carries the uniform grid's timestamps; without, samples are at
    ``i / imu.fps``. The acceleration frame ("global"/"sensor") is unchanged.
    """
    src = imu.name or "ImuSequence"
    fps = _check_fps(fps, src)
    t = imu.num_frames
    if imu.timestamps_s is None:
        pos = resample_times(t, imu.fps, fps)
        grid_s = None
    else:
        ts = imu.timestamps_s
        if t > 1 and not (np.diff(ts) > 0).all():
            raise InputError(src, "timestamps_s", "must be strictly increasing to resample")
        grid_s = ts[0] + np.arange(int(np.floor((ts[-1] - ts[0]) * fps + 1e-9)) + 1) / fps if t else ts[:0]
        pos = np.interp(grid_s, ts, np.arange(t, dtype=np.float64)) if t else grid_s
    i0, i1, a = _bracket(pos, t)
    return replace(
        imu, ori=_resample_rotations(imu.ori, i0, i1, a), acc_m_s2=lerp(imu.acc_m_s2, i0, i1, a),
        gyro_rad_s=None if imu.gyro_rad_s is None else lerp(imu.gyro_rad_s, i0, i1, a),
        fps=fps, timestamps_s=grid_s,
    )


__all__ = ["resample_imu", "resample_motion", "resample_times", "slerp_matrices"]
