"""TransPose evaluation: the literature's metrics as pure functions, and DIP-IMU / dataset runs.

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
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping

import numpy as np

from poseaug_stream.body.kinematics import forward_kinematics
from poseaug_stream.body.skeleton import Skeleton, load_skeleton
from poseaug_stream.mocap.joint_sets import IGNORED_JOINTS, SIP_JOINTS

log = logging.getLogger(__name__)

METRIC_KEYS = ("sip_deg", "ang_deg", "pos_cm", "mesh_cm", "jitter", "jitter_gt", "tran_err_1s_cm")
METRIC_LABELS = {
    "sip_deg": "SIP error (deg)", "ang_deg": "Angular error (deg)", "pos_cm": "Positional error (cm)",
    "mesh_cm": "Mesh error (cm)", "jitter": "Jitter (100 m/s^3)", "jitter_gt": "Jitter of ground truth (100 m/s^3)",
    "tran_err_1s_cm": "Translation error over 1 s (cm)",
}


def rotation_angle_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(..., 3, 3) x2 -> (...) angle of ``a^T b`` in radians, in [0, pi] (atan2 form: accurate near 0 and pi)."""
    m = np.swapaxes(np.asarray(a, dtype=np.float64), -1, -2) @ np.asarray(b, dtype=np.float64)
    cos = (np.trace(m, axis1=-2, axis2=-1) - 1.0) / 2.0
    skew = np.stack([m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]], -1)
    return np.arctan2(np.linalg.norm(skew, axis=-1) / 2.0, cos)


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
    gae = np.degrees(rotation_angle_between(gp, gt))  # (T, 24)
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


# ---------------------------------------------------------------------------------------------
# Evaluation runs


@dataclass
class EvalItem:
    """One test sequence: network input (T, 72), ground truth, and the body to pose it on."""

    name: str
    imu: np.ndarray
    true_local: np.ndarray
    true_trans: np.ndarray | None = None
    skeleton: Skeleton | None = None
    betas: np.ndarray | None = None


@dataclass
class EvalReport:
    """Metrics (mean over sequences), the per-sequence rows, what was skipped, and the sensor
    noise the scores were measured with (they depend on it as much as on the model)."""

    metrics: dict[str, float | None]
    per_sequence: list[dict[str, Any]]
    skipped: list[dict[str, str]] = field(default_factory=list)
    source: str = ""
    imu_noise: str | None = None     # noise preset added to synthetic IMU; None: none added (real sensors)
    imu_noise_seed: int | None = None
    imu_noise_from: str = ""         # why this noise: "the model's training setting", "as given (--imu-noise)", ...

    def as_json(self) -> dict[str, Any]:
        frames = int(sum(r["frames"] for r in self.per_sequence))
        return {**self.metrics, "source": self.source, "sequences": len(self.per_sequence), "frames": frames,
                "imu_noise": self.imu_noise, "imu_noise_seed": self.imu_noise_seed,
                "imu_noise_from": self.imu_noise_from, "skipped": self.skipped, "per_sequence": self.per_sequence}

    def noise_line(self) -> str | None:
        """One line saying which IMU noise the scores are for, or None when nothing was recorded."""
        why = f", {self.imu_noise_from}" if self.imu_noise_from else ""
        if self.imu_noise is None:
            return f"IMU noise: none added{why}" if self.imu_noise_from else None
        seed = f" (seed {self.imu_noise_seed})" if self.imu_noise != "none" and self.imu_noise_seed is not None else ""
        return f"IMU noise: {self.imu_noise}{seed}{why}"


def training_imu_noise(extra: Mapping[str, Any], source: str | Path) -> str | None:
    """The IMU noise preset a model was trained with, from the ``train_config`` in its metadata
    (what :func:`~poseaug_stream.mocap.train.train` saves); None when the metadata has none. The
    metadata is the file's untrusted text: a value that is not a known preset is an InputError."""
    from poseaug_stream.errors import InputError
    from poseaug_stream.imu.noise import NOISE_PRESETS

    config = extra.get("train_config") if isinstance(extra, Mapping) else None
    if config is None:
        return None
    if not isinstance(config, Mapping):
        raise InputError(source, "train_config", f"must be an object, got {type(config).__name__}")
    noise = config.get("imu_noise")
    if noise is None:
        return None
    if not isinstance(noise, str):
        raise InputError(source, "train_config.imu_noise", f"must be a string, got {type(noise).__name__}")
    if noise not in NOISE_PRESETS:
        raise InputError(source, "train_config.imu_noise", f"{noise[:40]!r} is not one of {NOISE_PRESETS}")
    return noise


def evaluate_items(net, items: Iterable[EvalItem], smpl: Any = None, progress: bool = False) -> EvalReport:
    """Run ``net`` over each item's whole sequence and score it. ``net`` is a TransPoseNet (the whole
    sequence at once, :func:`~poseaug_stream.mocap.model.predict_sequence`) or any
    :class:`~poseaug_stream.mocap.predictors.SequencePredictor`, e.g. an exported ONNX model stepped
    frame by frame (:class:`~poseaug_stream.mocap.predictors.OnnxPredictor`)."""
    from tqdm import tqdm

    from poseaug_stream.mocap.predictors import as_predictor

    model = as_predictor(net)
    rows = []
    for item in tqdm(list(items) if progress else items, desc="eval", unit="seq", disable=not progress):
        pred = model.predict(item.imu)
        err = sequence_errors(pred.local_rot, item.true_local, skeleton=item.skeleton, fps=model.fps,
                              smpl=smpl, betas=item.betas, pred_trans=pred.trans, true_trans=item.true_trans)
        rows.append({"name": item.name, "frames": int(len(item.imu)), **err})
    return EvalReport(aggregate(rows), rows)


def dip_items(dip_dir: str | Path, skipped: list[dict[str, str]]) -> Iterable[EvalItem]:
    """The DIP-IMU test split (subjects s_09, s_10; NaN gaps filled, 6 frames trimmed at each end);
    clips that still hold NaN are appended to ``skipped``."""
    from poseaug_stream.data.dip import DipNanError, find_dip_test_split, read_dip
    from poseaug_stream.imu.transpose_input import imu_transpose_input

    files = find_dip_test_split(dip_dir)
    for path in files:
        try:
            seq = read_dip(path, trim_frames=6)
        except DipNanError as exc:
            skipped.append({"file": str(path), "reason": str(exc)})
            continue
        yield EvalItem(seq.motion.name, imu_transpose_input(seq.imu).astype(np.float32), seq.motion.rotations,
                       None, seq.motion.skeleton(), seq.motion.betas)


def dataset_items(data_dir: str | Path, split: str = "test", imu_noise: str = "none", seed: int = 0,
                  cache_dir: str | Path | None = None) -> Iterable[EvalItem]:
    """Sequences of a dataset split with synthetic IMU (noise preset ``imu_noise``, seeded per file)."""
    from poseaug_stream.data.dataset import load_dataset
    from poseaug_stream.data.motion import load_motion
    from poseaug_stream.errors import InputError
    from poseaug_stream.imu.noise import noise_preset
    from poseaug_stream.mocap.dataset import MODEL_FPS, network_input, prepare_sequence

    noise = noise_preset(imu_noise)
    files = load_dataset(data_dir).files(split)
    if not files:
        raise InputError(data_dir, split, f"the dataset has no {split!r} sequences")
    for i, path in enumerate(files):
        motion = load_motion(path)
        if abs(motion.fps - MODEL_FPS) > 1e-6:
            from poseaug_stream.data.resample import resample_motion

            motion = resample_motion(motion, MODEL_FPS)
        feats = prepare_sequence(motion)
        yield EvalItem(motion.name or path.stem, network_input(feats, noise, seed=seed * 100003 + i),
                       motion.rotations, motion.trans_m, motion.skeleton(), motion.betas)


def evaluate_dip(net, dip_dir: str | Path, smpl: Any = None, progress: bool = False) -> EvalReport:
    """Metrics on the DIP-IMU test split of ``dip_dir`` (see :func:`dip_items`)."""
    skipped: list[dict[str, str]] = []
    report = evaluate_items(net, dip_items(dip_dir, skipped), smpl, progress)
    report.skipped, report.source = skipped, f"dip:{dip_dir}"
    report.imu_noise, report.imu_noise_from = None, "real sensors (DIP-IMU)"
    return report


def evaluate_dataset(net, data_dir: str | Path, split: str = "test", imu_noise: str = "none", seed: int = 0,
                     smpl: Any = None, progress: bool = False, imu_noise_from: str = "as given") -> EvalReport:
    """Metrics on a dataset split with synthetic IMU (see :func:`dataset_items`); ``imu_noise_from``
    says in the report why this noise was chosen."""
    report = evaluate_items(net, dataset_items(data_dir, split, imu_noise, seed), smpl, progress)
    report.source = f"dataset:{data_dir}:{split}:imu_noise={imu_noise}"
    report.imu_noise, report.imu_noise_from = imu_noise, imu_noise_from
    report.imu_noise_seed = None if imu_noise == "none" else seed
    return report


def format_table(report: EvalReport) -> str:
    """The metrics as a two-column text table (unavailable ones say why)."""
    lines = [f"{report.source}: {len(report.per_sequence)} sequences, "
             f"{sum(r['frames'] for r in report.per_sequence)} frames"
             + (f", {len(report.skipped)} skipped" if report.skipped else "")]
    if report.noise_line():
        lines.append(f"  {report.noise_line()}")
    width = max(len(v) for v in METRIC_LABELS.values())
    for k in METRIC_KEYS:
        v = report.metrics.get(k)
        if v is None:
            why = {"mesh_cm": "unavailable (needs a real SMPL model file, --smpl)",
                   "tran_err_1s_cm": "unavailable (no ground-truth translation)"}.get(k, "unavailable")
            text = why
        else:
            text = f"{v:.2f}" if math.isfinite(v) else str(v)
        lines.append(f"  {METRIC_LABELS[k]:<{width}}  {text}")
    return "\n".join(lines)
