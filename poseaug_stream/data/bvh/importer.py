"""BVH -> ``MotionSequence`` for the importer table, and the quality report of an import.

``read_bvh_motion`` is what ``poseaug_stream.data.importers`` calls for ``.bvh`` (native rate);
``import_bvh`` also resamples (60 Hz by default) and measures the result against the source at
the output frame times: bone-direction error per mapped SMPL joint and foot slip.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from poseaug_stream.body.skeleton import JOINT_NAMES
from poseaug_stream.data.bvh.mapping import MappingSpec
from poseaug_stream.data.bvh.quality import bone_error_report, bone_errors_of, foot_contacts, foot_slip
from poseaug_stream.data.bvh.retarget import RetargetResult, retarget_bvh
from poseaug_stream.data.motion import MotionSequence


def read_bvh_motion(path: str | Path, mapping: str | Path | MappingSpec | None = None, unit: str | None = None,
                    height_m: float | str | None = None, gender: str = "neutral", floor: str | None = None) -> MotionSequence:
    """A BVH file retargeted onto the SMPL-24 body, at the file's own frame rate.

    Options as :func:`poseaug_stream.data.bvh.retarget.retarget_clip`; ``mapping`` may be a
    TOML/JSON file. ``extras["foot_contact"]`` (T, 2) bool holds the left/right foot contacts.
    """
    return retarget_bvh(path, mapping=mapping, unit=unit, height_m=height_m, gender=gender, floor=floor).motion


@dataclass(frozen=True)
class BvhImport:
    """An imported clip at the output rate and its quality report (JSON-able dict)."""

    motion: MotionSequence
    report: dict[str, Any]
    retarget: RetargetResult


def import_bvh(path: str | Path, fps: float | None = 60.0, mapping: str | Path | MappingSpec | None = None,
               unit: str | None = None, height_m: float | str | None = None, gender: str = "neutral",
               floor: str | None = None) -> BvhImport:
    """Retarget a BVH file, resample it to ``fps`` (None: keep) and report on the result."""
    from poseaug_stream.data.resample import lerp, resample_motion, resample_times

    res = retarget_bvh(path, mapping=mapping, unit=unit, height_m=height_m, gender=gender, floor=floor)
    motion, points = res.motion, res.source_points
    if fps is not None and abs(fps - motion.fps) > 1e-9:
        pos = resample_times(motion.num_frames, motion.fps, fps)  # output frames in source-frame units
        i0 = np.clip(np.floor(pos + 1e-9).astype(np.int64), 0, motion.num_frames - 1)
        i1 = np.minimum(i0 + 1, motion.num_frames - 1)
        points = lerp(points, i0, i1, np.clip(pos - i0, 0.0, 1.0))
        motion = resample_motion(motion, fps)
    skel = motion.skeleton()
    _, joints = motion.forward_kinematics()
    contacts, point_contacts = foot_contacts(joints, motion.fps, skel)
    motion = replace(motion, extras={**motion.extras, "foot_contact": contacts})
    return BvhImport(motion, retarget_report(res, motion, points, joints, point_contacts), res)


def retarget_report(res: RetargetResult, motion: MotionSequence, source_points: np.ndarray,
                    joints_m: np.ndarray, point_contacts: np.ndarray) -> dict[str, Any]:
    """The quality report of ``motion`` (the output, any rate) against ``source_points`` (T, 24, 3)
    at the same frames; ``joints_m`` (T, 24, 3) its FK, ``point_contacts`` (T, 2, 2) its heel/toe
    contacts. Angles in degrees over all measured bones and frames (``mean_bone_dir_err_deg``,
    ``max_bone_dir_err_deg``) and per SMPL joint (bone parent -> joint, ``per_joint``), split into
    structural and tracking parts, with joint offsets (:func:`~.quality.bone_error_report`); foot slip
    in cm/s of the result and of the scaled source on the same stance frames; ``frames``/``fps``
    of the output and ``source_frames``/``source_fps``; the mapping, unit, scale and up axis."""
    rotations, _ = motion.forward_kinematics()
    errors = bone_errors_of(rotations, joints_m, source_points, res.base_rotations, res.base_points,
                            motion.skeleton().offsets_m, res.measured)
    mapped = res.mapping.mapped
    return {
        "file": res.motion.source.split(":", 2)[-1],
        "mapping": res.mapping.name,
        "joints": {JOINT_NAMES[k]: res.mapping.labels[k] for k in range(24) if mapped[k]},
        "joints_mapped": int(mapped.sum()),
        "joints_placed_by_arc_length": [JOINT_NAMES[k] for k in np.flatnonzero(res.mapping.placed)],
        "bones_measured": int(res.measured.sum()),
        **bone_error_report(errors, res.mapping.labels),
        "frames": motion.num_frames,
        "fps": motion.fps,
        "duration_s": _r(motion.duration_s),
        "source_frames": res.motion.num_frames,
        "source_fps": res.source_fps,
        "unit": res.unit,
        "unit_m": res.unit_m,
        "up_axis": res.up_axis,
        "base_pose": res.base_pose,
        "scale_m_per_unit": res.scale,
        "source_leg_length_m": _r(res.source_leg_m),
        "foot_slip": {"retargeted": _rd(foot_slip(joints_m, point_contacts, motion.fps)),
                      "source_scaled": _rd(foot_slip(source_points, point_contacts, motion.fps))},
    }


def _r(x: float) -> float:
    return float(round(float(x), 4))


def _rd(d: dict[str, float]) -> dict[str, float]:
    return {k: _r(v) for k, v in d.items()}
