"""Retargeting quality: bone-direction error, foot contacts and foot slip on the SMPL-24 body.

Everything here works on global joint positions in metres, Y up (y = 0 is the floor), so the
same functions measure a retargeted clip and the source it came from.

Retargeting matches bone *directions*; the bone lengths stay SMPL's (the source is scaled to
SMPL's leg length), so joints sit some centimetres from the source's even where every direction
is exact (:func:`joint_offset_m`). Where a direction is not exact (bones leaving the pelvis and
the chest, whose SMPL joints are rigid with their segment), the error splits into a
*structural* part, the angle already present in the base pose (the rigs put their hips or
spine joints in different places; no motion removes it), and a *tracking* part, how far the
source bone turns away from that base-pose offset in the frame of the SMPL parent joint
(the source bends where SMPL's rigid segment cannot).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from poseaug_stream.body.skeleton import JOINT_NAMES, PARENTS, Skeleton

# A heel (ankle joint) or toe joint counts as on the floor when its sole point is this close to
# y = 0: 3 cm absorbs soft-tissue and marker noise without taking the low part of a swing.
CONTACT_HEIGHT_M = 0.03
# ... and when it moves slower than this horizontally: a foot brushing the floor mid-swing
# travels at > 1 m/s, a planted foot that slips (what we want to measure) much slower.
CONTACT_SPEED_M_S = 1.0
_FOOT_POINTS = ((7, 10), (8, 11))  # (ankle = heel, toe joint) of the left and right foot


def angle_between_vectors_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(...,) angle in degrees between vectors (..., 3), NaN where either has zero length."""
    na, nb = np.linalg.norm(a, axis=-1), np.linalg.norm(b, axis=-1)
    # arctan2 of |a x b| and a.b stays accurate for small angles where arccos(cos) does not
    ang = np.degrees(np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), np.sum(a * b, axis=-1)))
    return np.where((na < 1e-9) | (nb < 1e-9), np.nan, ang)


def _bones(points: np.ndarray) -> np.ndarray:
    """(..., 24, 3) points -> (..., 23, 3) vectors parent(k) -> k for k = 1..23."""
    return points[..., 1:, :] - points[..., np.array(PARENTS[1:]), :]


def _per_bone(values: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """(..., 23) values of bones 1..23 -> (..., 24) by SMPL joint, NaN at 0 and where not ``valid``."""
    out = np.full(values.shape[:-1] + (24,), np.nan)
    out[..., 1:] = np.where(valid[1:], values, np.nan)
    return out


def bone_direction_error_deg(smpl_joints: np.ndarray, source_points: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """(T, 24) angle in degrees between the SMPL bone parent(k)->k and the source bone between
    the mapped source points, NaN where ``valid[k]`` (24,) is False or a bone has zero length.

    ``smpl_joints`` and ``source_points`` are (T, 24, 3) in any common frame (only directions count).
    """
    return _per_bone(angle_between_vectors_deg(_bones(smpl_joints), _bones(source_points)), valid)


def structural_bone_error_deg(base_rotations: np.ndarray, base_points: np.ndarray, offsets_m: np.ndarray,
                              valid: np.ndarray) -> np.ndarray:
    """(24,) bone-direction error in degrees of the base pose: SMPL bone parent(k)->k, the rest
    offset ``offsets_m[k]`` (24, 3) turned by the parent's global rotation ``base_rotations``
    (24, 3, 3), against the source bone between ``base_points`` (24, 3). NaN where not ``valid``."""
    smpl = np.einsum("kab,kb->ka", base_rotations[np.array(PARENTS[1:])], offsets_m[1:])
    return _per_bone(angle_between_vectors_deg(smpl, _bones(base_points)), valid)


def tracking_bone_error_deg(rotations: np.ndarray, source_points: np.ndarray, base_rotations: np.ndarray,
                            base_points: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """(T, 24) how far in degrees each source bone has turned, in the frame of the SMPL parent
    joint, from where it was in the base pose: the error on top of the structural one that the
    SMPL joint does not follow. ``rotations`` (T, 24, 3, 3) SMPL global rotations and
    ``source_points`` (T, 24, 3) per frame; ``base_*`` as :func:`structural_bone_error_deg`.
    Zero for a bone the retargeting matches exactly and for one rigid with the parent segment."""
    par = np.array(PARENTS[1:])
    now = np.einsum("tkba,tkb->tka", rotations[:, par], _bones(source_points))  # R_parent^T d
    base = np.einsum("kba,kb->ka", base_rotations[par], _bones(base_points))
    return _per_bone(angle_between_vectors_deg(now, base[None]), valid)


def joint_offset_m(smpl_joints: np.ndarray, source_points: np.ndarray) -> np.ndarray:
    """(T, 24) distance in metres of each SMPL joint from its mapped source point (NaN where
    unmapped): what SMPL's bone lengths (and upstream direction errors) leave between the bodies."""
    return np.linalg.norm(smpl_joints - source_points, axis=-1)


@dataclass(frozen=True)
class BoneErrors:
    """Errors of a retargeted clip against its source, per frame and SMPL joint (bone
    parent(k) -> k; NaN where the bone is not measured): ``direction_deg`` (T, 24) the total
    bone-direction error, ``structural_deg`` (24,) its base-pose part, ``tracking_deg`` (T, 24)
    the per-frame residual on top of it, ``offset_m`` (T, 24) joint to source point distance,
    ``length_ratio`` (24,) scaled source bone length / SMPL bone length in the base pose."""

    direction_deg: np.ndarray
    structural_deg: np.ndarray
    tracking_deg: np.ndarray
    offset_m: np.ndarray
    length_ratio: np.ndarray
    measured: np.ndarray


def bone_errors_of(rotations: np.ndarray, joints_m: np.ndarray, source_points: np.ndarray, base_rotations: np.ndarray,
                   base_points: np.ndarray, offsets_m: np.ndarray, measured: np.ndarray) -> BoneErrors:
    """All of :class:`BoneErrors` for SMPL ``rotations`` (T, 24, 3, 3) global and ``joints_m``
    (T, 24, 3) against ``source_points`` (T, 24, 3); the base pose as :func:`structural_bone_error_deg`."""
    return BoneErrors(bone_direction_error_deg(joints_m, source_points, measured),
                      structural_bone_error_deg(base_rotations, base_points, offsets_m, measured),
                      tracking_bone_error_deg(rotations, source_points, base_rotations, base_points, measured),
                      joint_offset_m(joints_m, source_points),
                      _per_bone(np.linalg.norm(_bones(base_points), axis=-1) /
                                np.maximum(np.linalg.norm(offsets_m[1:], axis=-1), 1e-9), measured),
                      np.asarray(measured, bool))


def bone_error_report(errors: BoneErrors, labels: Sequence[str]) -> dict[str, Any]:
    """JSON-able report of :class:`BoneErrors` (``labels``: the source point of each SMPL joint):
    ``per_joint`` {name of each measured bone's joint: source, mean_deg, max_deg (direction
    error), structural_deg, tracking_mean_deg, tracking_max_deg, offset_mean_cm, offset_max_cm,
    length_ratio (source / SMPL bone length)}
    and clip-wide means (offsets over every mapped joint), maxima and the joints of the maxima."""
    d, st, tr, off = errors.direction_deg, errors.structural_deg, errors.tracking_deg, 100 * errors.offset_m
    measured = np.flatnonzero(errors.measured)
    mapped = np.flatnonzero(np.isfinite(off).all(axis=0))
    per_joint = {JOINT_NAMES[k]: {"source": labels[k], "mean_deg": _r(np.nanmean(d[:, k])),
                                  "max_deg": _r(np.nanmax(d[:, k])), "structural_deg": _r(st[k]),
                                  "tracking_mean_deg": _r(np.nanmean(tr[:, k])),
                                  "tracking_max_deg": _r(np.nanmax(tr[:, k])),
                                  "offset_mean_cm": _r(np.nanmean(off[:, k])),
                                  "offset_max_cm": _r(np.nanmax(off[:, k])),
                                  "length_ratio": _r(errors.length_ratio[k])}
                 for k in measured}

    def worst(values: np.ndarray, ks: np.ndarray) -> tuple[float, str | None]:
        if ks.size == 0 or not np.isfinite(values[..., ks]).any():
            return float("nan"), None
        per = np.nanmax(values[..., ks].reshape(-1, ks.size), axis=0)
        i = int(np.nanargmax(per))
        return _r(per[i]), JOINT_NAMES[ks[i]]

    d_max, d_joint = worst(d, measured)
    st_max, st_joint = worst(st, measured)
    tr_max, tr_joint = worst(tr, measured)
    off_max, off_joint = worst(off, mapped)
    return {
        "matched": "bone directions; bone lengths are SMPL's (the source scaled to SMPL's leg length)",
        "mean_bone_dir_err_deg": _r(np.nanmean(d[:, measured])) if measured.size else float("nan"),
        "max_bone_dir_err_deg": d_max, "max_bone_dir_err_joint": d_joint,
        "max_structural_err_deg": st_max, "max_structural_err_joint": st_joint,
        "mean_tracking_err_deg": _r(np.nanmean(tr[:, measured])) if measured.size else float("nan"),
        "max_tracking_err_deg": tr_max, "max_tracking_err_joint": tr_joint,
        "mean_joint_offset_cm": _r(np.nanmean(off[:, mapped])) if mapped.size else float("nan"),
        "max_joint_offset_cm": off_max, "max_joint_offset_joint": off_joint,
        "per_joint": per_joint,
    }


def describe_bone_errors(report: dict[str, Any], sep: str = "; ") -> str:
    """One line (or lines, with ``sep="\\n"``) saying what a retargeting report measures: the
    matched bone directions, their error split into rig geometry and tracking, and how far the
    joints are from the source's because the bone lengths are SMPL's."""
    r = report
    if not np.isfinite(r["mean_bone_dir_err_deg"]):
        return "no bone measured"
    parts = [f"bone directions matched, lengths SMPL's: direction error mean {r['mean_bone_dir_err_deg']:.2f} deg, "
             f"max {r['max_bone_dir_err_deg']:.1f} deg ({r['max_bone_dir_err_joint']})",
             f"of it rig geometry (in the base pose, constant) up to {r['max_structural_err_deg']:.1f} deg "
             f"({r['max_structural_err_joint']}), tracking up to {r['max_tracking_err_deg']:.1f} deg "
             f"({r['max_tracking_err_joint']})"]
    if np.isfinite(r["mean_joint_offset_cm"]):
        parts.append(f"joints {r['mean_joint_offset_cm']:.1f} cm from the source's on average, max "
                     f"{r['max_joint_offset_cm']:.1f} cm ({r['max_joint_offset_joint']})")
    return sep.join(parts)


def _r(x: float) -> float:
    return float(round(float(x), 4))


def sole_heights(joints_m: np.ndarray, skeleton: Skeleton) -> np.ndarray:
    """(T, 2, 2) height above the floor of the sole under the (heel, toe) of the (left, right) foot.

    The heel sole is the ankle joint minus its rest height above the floor, the toe sole the toe
    joint minus the same for the toe joint (SMPL joints sit inside the foot).
    """
    floor = skeleton.floor_height_m
    idx = np.array(_FOOT_POINTS)
    rest = skeleton.rest_joints_m[idx, 1] - floor  # (2, 2)
    return joints_m[:, idx, 1] - rest[None]


def foot_contacts(joints_m: np.ndarray, fps: float, skeleton: Skeleton) -> tuple[np.ndarray, np.ndarray]:
    """Contacts from heights and speeds: ``(T, 2)`` bool per foot and ``(T, 2, 2)`` bool per
    (foot, heel/toe) point. ``joints_m`` (T, 24, 3) metres, Y up, floor at y = 0."""
    h = sole_heights(joints_m, skeleton)
    speed = horizontal_speed(joints_m[:, np.array(_FOOT_POINTS)], fps)
    point = (h < CONTACT_HEIGHT_M) & (speed < CONTACT_SPEED_M_S)
    return point.any(axis=-1), point


def horizontal_speed(points_m: np.ndarray, fps: float) -> np.ndarray:
    """(T, ...) horizontal (x, z) speed in m/s of points (T, ..., 3) by central differences."""
    xz = points_m[..., [0, 2]]
    if xz.shape[0] < 2:
        return np.zeros(xz.shape[:-1])
    return np.linalg.norm(np.gradient(xz, axis=0), axis=-1) * fps


def foot_slip(joints_m: np.ndarray, point_contact: np.ndarray, fps: float) -> dict[str, float]:
    """Slip of planted feet: horizontal speed of the slowest contact point of each foot in contact.

    ``point_contact`` (T, 2, 2) from :func:`foot_contacts` (possibly of another clip of the same
    length, to compare source and result on the same stance frames). Returns mean, median and 95th
    percentile speed in cm/s over foot-contact frames (the mean is also the slide in cm per
    second of stance) and the stance fraction (foot-frames in contact / all foot-frames); NaN
    speeds when no foot touches the floor.
    """
    speed = horizontal_speed(joints_m[:, np.array(_FOOT_POINTS)], fps)  # (T, 2, 2)
    planted = np.where(point_contact, speed, np.inf).min(axis=-1)  # (T, 2)
    s = planted[np.isfinite(planted)]
    frames = point_contact.shape[0]
    if s.size == 0:
        return {"mean_cm_s": float("nan"), "median_cm_s": float("nan"), "p95_cm_s": float("nan"), "stance_fraction": 0.0}
    return {"mean_cm_s": float(100 * s.mean()), "median_cm_s": float(100 * np.median(s)),
            "p95_cm_s": float(100 * np.percentile(s, 95)), "stance_fraction": float(s.size / (2 * frames))}
