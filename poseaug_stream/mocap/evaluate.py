"""TransPose evaluation runs: DIP-IMU and dataset splits scored with the literature's metrics.

The metrics themselves (SIP, angular, positional, mesh, jitter, 1 s translation error) are the
pure functions of :mod:`poseaug_stream.body.metrics`, shared with the live session scoring; this
module runs a model over test sequences, scores each and reports the means.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping

import numpy as np

from poseaug_stream.body.metrics import METRIC_KEYS, aggregate, sequence_errors
from poseaug_stream.body.skeleton import Skeleton

log = logging.getLogger(__name__)

METRIC_LABELS = {
    "sip_deg": "SIP error (deg)", "ang_deg": "Angular error (deg)", "pos_cm": "Positional error (cm)",
    "mesh_cm": "Mesh error (cm)", "jitter": "Jitter (100 m/s^3)", "jitter_gt": "Jitter of ground truth (100 m/s^3)",
    "tran_err_1s_cm": "Translation error over 1 s (cm)",
}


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
