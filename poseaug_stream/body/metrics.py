"""The TransPose literature's pose metrics as pure numpy functions (no torch, no training code).

Metrics as TransPose's ``evaluate.py`` (``PoseEvaluator`` over articulate's
``FullMotionEvaluator``): the ignored joints (0, 7, 8, 10, 11, 20, 21, 22, 23) are set to
identity in both the predicted and the true local rotations, both are posed by forward kinematics
on the same body without translation, and per frame and joint:

- ``sip_deg``: global rotation angle error at the hips and shoulders (joints 1, 2, 16, 17);
- ``ang_deg``: global rotation angle error over all 24 joints;
- ``pos_cm``: joint position error with the root joints aligned, centimetres;
- ``mesh_cm``: vertex position error, root aligned, centimetres (only with a real SMPL model);
- ``jitter``: mean jerk of the predicted joints, ``|p[t+3] - 3p[t+2] + 3p[t+1] - p[t]| fps^3``,
  in units of 100 m/s^3 (``jitter_gt``: the same of the ground truth).

Each is the mean over frames and joints of one sequence, then the mean over sequences.
Additionally, where the ground truth has translation, ``tran_err_1s_cm``: the error of the root's
displacement over 1 s windows (articulate's translation error), centimetres, averaged over the
sequences longer than 1 s.

Here because both sides score poses: the offline evaluation runs
(:mod:`poseaug_stream.mocap.evaluate`) and the live session scoring
(:mod:`poseaug_stream.stream.session_eval`), which must not import training code.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from poseaug_stream.body.joint_sets import IGNORED_JOINTS, SIP_JOINTS
from poseaug_stream.body.kinematics import forward_kinematics
from poseaug_stream.body.rotations import angle_between
from poseaug_stream.body.skeleton import Skeleton, load_skeleton

METRIC_KEYS = ("sip_deg", "ang_deg", "pos_cm", "mesh_cm", "jitter", "jitter_gt", "tran_err_1s_cm")


def mask_ignored(local_rot: np.ndarray) -> np.ndarray:
    """A float64 copy of (T, 24, 3, 3) local rotations with the ignored joints set to identity."""
    out = np.array(local_rot, dtype=np.float64, copy=True)
    out[:, list(IGNORED_JOINTS)] = np.eye(3)
    return out


def jerk(points: np.ndarray, fps: float) -> np.ndarray:
    """(T, J, 3) -> (T-3, J) third-difference magnitude times fps^3 (m/s^3)."""
    p = np.asarray(points, dtype=np.float64)
    if len(p) < 4:
        return np.zeros((0,) + p.shape[1:-1])
    return np.linalg.norm((p[3:] - 3 * p[2:-1] + 3 * p[1:-2] - p[:-3]) * fps**3, axis=-1)


def sequence_errors(pred_local: np.ndarray, true_local: np.ndarray, *, skeleton: Skeleton | None = None,
                    fps: float = 60.0, smpl: Any = None, betas: np.ndarray | None = None,
                    pred_trans: np.ndarray | None = None, true_trans: np.ndarray | None = None) -> dict[str, float | None]:
    """The metrics of one sequence (see the module docstring). ``pred_local``/``true_local`` are
    (T, 24, 3, 3) local rotations; ``skeleton`` the body both are posed on (default: neutral, or
    the SMPL model's joints when ``smpl`` is given, which also enables ``mesh_cm``); the
    translations (T, 3), when both are given, enable ``tran_err_1s_cm``."""
    p, t = mask_ignored(pred_local), mask_ignored(true_local)
    if p.shape != t.shape or p.ndim != 4 or p.shape[1:] != (24, 3, 3):
        raise ValueError(f"pred and true must both be (T, 24, 3, 3), got {p.shape} and {t.shape}")
    if smpl is not None:
        from poseaug_stream.body.smpl_model import smpl_joints

        skeleton = (skeleton or load_skeleton("neutral")).with_rest_joints(smpl_joints(smpl, betas))
    skeleton = skeleton or load_skeleton("neutral")
    zeros = np.zeros((len(p), 3))
    gp, jp = forward_kinematics(p, zeros, skeleton)
    gt, jt = forward_kinematics(t, zeros, skeleton)
    gae = np.degrees(angle_between(gp, gt))  # (T, 24); float64, as both poses are
    jp_aligned = jp - jp[:, :1] + jt[:, :1]
    out: dict[str, float | None] = {
        "sip_deg": float(gae[:, list(SIP_JOINTS)].mean()),
        "ang_deg": float(gae.mean()),
        "pos_cm": float(np.linalg.norm(jp_aligned - jt, axis=-1).mean() * 100.0),
        "mesh_cm": None,
        "jitter": float(jerk(jp, fps).mean() / 100.0) if len(p) >= 4 else 0.0,
        "jitter_gt": float(jerk(jt, fps).mean() / 100.0) if len(p) >= 4 else 0.0,
        "tran_err_1s_cm": None,
    }
    if smpl is not None:
        from poseaug_stream.body.smpl_model import smpl_vertices

        vp = smpl_vertices(smpl, p, zeros, betas)
        vt = smpl_vertices(smpl, t, zeros, betas)
        offset = (jt[:, :1] - jp[:, :1])
        out["mesh_cm"] = float(np.linalg.norm(vp + offset - vt, axis=-1).mean() * 100.0)
    f = int(round(fps))
    if pred_trans is not None and true_trans is not None and len(p) > f:
        rp = np.asarray(pred_trans, dtype=np.float64)
        rt = np.asarray(true_trans, dtype=np.float64)
        out["tran_err_1s_cm"] = float(np.linalg.norm((rp[f:] - rp[:-f]) - (rt[f:] - rt[:-f]), axis=-1).mean() * 100.0)
    return out


def aggregate(per_sequence: list[dict[str, float | None]]) -> dict[str, float | None]:
    """Mean over sequences of each metric, over the sequences that have it (a clip of 1 s or less
    has no 1 s translation error); None when no sequence has it."""
    out: dict[str, float | None] = {}
    for k in METRIC_KEYS:
        vals = [s.get(k) for s in per_sequence if s.get(k) is not None]
        out[k] = float(np.mean(vals)) if vals else None
    return out
