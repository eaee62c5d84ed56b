"""Virtual IMU synthesis: orientations, accelerations and angular rates from a motion clip.

Orientation of a sensor = global rotation of its site's joint, optionally times a per-site
mounting rotation (``R_sensor = R_joint @ R_mount``). Acceleration = second finite difference of
the site position with TransPose's smoothing (see :func:`finite_difference_acc`). Positions come
from the skeleton (a point on the bone, :mod:`poseaug_stream.imu.sites`) or, when the caller has a
real SMPL mesh, from the mesh vertices TransPose uses (mesh mode); this module takes the vertex
array so it does not depend on an SMPL loader.
"""

from __future__ import annotations

import logging

import numpy as np

from poseaug_stream.data.motion import MotionSequence
from poseaug_stream.errors import InputError
from poseaug_stream.imu.frames import global_free_acc_to_sensor_specific_force, orientation_to_gyro
from poseaug_stream.data.imu_sequence import ACC_FRAMES, ImuSequence
from poseaug_stream.imu.sites import ImuSite, load_sites

log = logging.getLogger(__name__)

# TransPose smooths over 4 frames at 60 Hz (+-67 ms); other rates scale n to keep that span.
REFERENCE_FPS = 60.0
END_MODES = ("zero", "reflect")


def smoothing_frames(fps: float, smooth_n: int = 4) -> int:
    """Frames n of the smoothed second difference at ``fps`` for ``smooth_n`` given at 60 Hz:
    ``max(1, round(smooth_n * fps / 60))`` (4 at 60 Hz, 8 at 120 Hz, 2 at 30 Hz)."""
    if int(smooth_n) != smooth_n or smooth_n < 1:
        raise ValueError(f"smooth_n must be a positive integer, got {smooth_n}")
    return max(1, int(round(smooth_n * fps / REFERENCE_FPS)))


def finite_difference_acc(pos_m: np.ndarray, fps: float, n: int, ends: str = "zero") -> np.ndarray:
    """(T, ..., 3) positions in metres at ``fps`` Hz -> (T, ..., 3) acceleration in m/s^2.

    As TransPose's ``_syn_acc``: the central difference ``(p[t-1] - 2p[t] + p[t+1]) fps^2``
    everywhere, then for ``t in [n, T-n)`` the wider ``(p[t-n] - 2p[t] + p[t+n]) fps^2 / n^2``
    (the same second derivative seen over +-n frames, which averages out jitter). The first and
    last frame have no neighbour on one side: ``ends="zero"`` sets them to 0 (TransPose pads
    with zeros); ``ends="reflect"`` mirrors the acceleration series there (half-sample
    symmetric, so each end frame takes its neighbour's value), which keeps constant
    accelerations continuous. Needs T >= 3.
    """
    pos = np.asarray(pos_m, dtype=np.float64)
    if pos.ndim < 2 or pos.shape[-1] != 3:
        raise ValueError(f"expected positions (T, ..., 3), got {pos.shape}")
    if pos.shape[0] < 3:
        raise ValueError(f"need at least 3 frames for a second difference, got {pos.shape[0]}")
    if ends not in END_MODES:
        raise ValueError(f"ends must be one of {END_MODES}, got {ends!r}")
    if n < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    fps2 = float(fps) ** 2
    acc = np.zeros_like(pos)
    acc[1:-1] = (pos[:-2] - 2.0 * pos[1:-1] + pos[2:]) * fps2
    if n > 1 and pos.shape[0] > 2 * n:
        acc[n:-n] = (pos[: -2 * n] - 2.0 * pos[n:-n] + pos[2 * n:]) * (fps2 / n**2)
    if ends == "reflect":
        acc[0], acc[-1] = acc[1], acc[-2]
    return acc


def _check_mounting(mounting: np.ndarray | None, num_sites: int, src: str) -> np.ndarray | None:
    if mounting is None:
        return None
    m = np.asarray(mounting, dtype=np.float64)
    if m.shape != (num_sites, 3, 3):
        raise InputError(src, "mounting", f"must be ({num_sites}, 3, 3), got {m.shape}")
    err = np.abs(np.swapaxes(m, -1, -2) @ m - np.eye(3)).max()
    if not np.isfinite(m).all() or err > 1e-6 or (np.linalg.det(m) < 0).any():
        raise InputError(src, "mounting", "must be rotation matrices (orthonormal, det +1)")
    return m


def site_positions(
    motion: MotionSequence,
    sites: tuple[ImuSite, ...],
    global_rot: np.ndarray,
    joints_m: np.ndarray,
    vertices: np.ndarray | None = None,
) -> np.ndarray:
    """(T, S, 3) site positions in metres: mesh vertices when ``vertices`` (T, V, 3) is given,
    else ``p_joint + G_joint @ local_offset`` on the motion's skeleton (``global_rot`` (T, 24, 3, 3)
    and ``joints_m`` (T, 24, 3) from forward kinematics)."""
    src = motion.name or "MotionSequence"
    if vertices is not None:
        v = np.asarray(vertices, dtype=np.float64)
        idx = [s.smpl_vertex for s in sites]
        if v.ndim != 3 or v.shape[0] != motion.num_frames or v.shape[2] != 3:
            raise InputError(src, "vertices", f"must be ({motion.num_frames}, V, 3), got {v.shape}")
        if v.shape[1] <= max(idx):
            raise InputError(src, "vertices", f"{v.shape[1]} vertices, sites need index {max(idx)} (an SMPL mesh has 6890)")
        pos = v[:, idx]
        if not np.isfinite(pos).all():
            raise InputError(src, "vertices", "site vertices contain NaN or Inf")
        return pos
    skel = motion.skeleton()
    joint_idx = [s.joint for s in sites]
    local = np.stack([s.local_offset_m(skel) for s in sites])  # (S, 3)
    return joints_m[:, joint_idx] + np.einsum("tsij,sj->tsi", global_rot[:, joint_idx], local)


def synthesize_imu(
    motion: MotionSequence,
    *,
    frame: str = "global",
    smooth_n: int = 4,
    mounting: np.ndarray | None = None,
    vertices: np.ndarray | None = None,
    sites: tuple[ImuSite, ...] | None = None,
    ends: str = "zero",
) -> ImuSequence:
    """Virtual IMU readings of ``motion`` at its frame rate.

    Args:
        motion: T >= 3 frames on the SMPL-24 body.
        frame: "global" -> ``acc_m_s2`` is global free acceleration (gravity excluded, what
            TransPose consumes); "sensor" -> specific force in the sensor frame
            ``R_sensor^T (a - g)`` (a sensor at rest reads +9.81 along global up).
        smooth_n: TransPose's smoothing span in frames at 60 Hz, scaled with fps
            (:func:`smoothing_frames`).
        mounting: optional (S, 3, 3) sensor-to-joint rotations, ``R_sensor = R_joint @ R_mount``.
        vertices: optional (T, V, 3) SMPL mesh vertices in metres (mesh mode).
        sites: the sites (default :func:`~poseaug_stream.imu.sites.load_sites`).
        ends: "zero" or "reflect", the end frames of the acceleration (:func:`finite_difference_acc`).

    Returns:
        :class:`ImuSequence` with ``ori`` (T, S, 3, 3), ``acc_m_s2`` (T, S, 3) and
        ``gyro_rad_s`` (T, S, 3) in the sensor frame, and ``mounting`` as given.
    """
    src = motion.name or "MotionSequence"
    if frame not in ACC_FRAMES:
        raise InputError(src, "frame", f"must be one of {ACC_FRAMES}, got {frame!r}")
    if ends not in END_MODES:
        raise InputError(src, "ends", f"must be one of {END_MODES}, got {ends!r}")
    if motion.num_frames < 3:
        raise InputError(src, "rotations", f"need at least 3 frames to synthesize accelerations, got {motion.num_frames}")
    sites = load_sites() if sites is None else tuple(sites)
    mount = _check_mounting(mounting, len(sites), src)
    try:
        n = smoothing_frames(motion.fps, smooth_n)
    except ValueError as exc:
        raise InputError(src, "smooth_n", str(exc)) from exc

    global_rot, joints_m = motion.forward_kinematics()
    ori = global_rot[:, [s.joint for s in sites]]  # (T, S, 3, 3)
    if mount is not None:
        ori = ori @ mount
    pos = site_positions(motion, sites, global_rot, joints_m, vertices)
    acc = finite_difference_acc(pos, motion.fps, n, ends)
    if frame == "sensor":
        acc = global_free_acc_to_sensor_specific_force(acc, ori)
    gyro = orientation_to_gyro(ori, motion.fps)
    mode = "skeleton" if vertices is None else "mesh"
    log.debug("synthesized %d frames x %d sensors (%s mode, n=%d, frame=%s)", motion.num_frames, len(sites), mode, n, frame)
    return ImuSequence(
        ori=ori, acc_m_s2=acc, fps=motion.fps, frame=frame, sites=tuple(s.name for s in sites),
        name=motion.name, source=f"virtual:{mode}:{motion.source or motion.name}", gyro_rad_s=gyro,
        mounting=mount,
    )
