"""The fingerprint of every unit of a study: what decides whether a recorded unit is still valid.

A unit of ``state.json`` whose recorded fingerprint equals the one computed now is skipped (see
:mod:`.scheduler`), so these values are a file format: a result folder written by an earlier
version resumes only if the same settings hash to the same strings. Each function hashes plain
JSON (settings as dicts, upstream fingerprints as strings), never an object's repr or a module
path, so that moving or renaming code changes no fingerprint (``tests/study/test_fingerprints.py``
pins them for a fixed config).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict
from typing import Any

from poseaug_stream.augment.physics.config import FIELDS_ADDED_LATER


def fingerprint(*parts: Any) -> str:
    """A short stable hash of JSON-able ``parts``."""
    text = json.dumps(parts, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def data_fingerprint(settings: Any, data_version: str | None = None) -> str:
    """Unit ``data``: the ``[data]`` settings (a dataclass), plus ``data_version`` when the
    settings do not determine the content (the reference's corpus)."""
    if data_version is None:
        return fingerprint("data", asdict(settings))
    return fingerprint("data", asdict(settings), data_version)


def vae_fingerprint(data_fp: str, vae_settings: Any, decoder: str) -> str:
    """Unit ``vae/<decoder>``: the data and the ``[vae]`` training settings."""
    return fingerprint("vae", data_fp, asdict(vae_settings), decoder)


def prior_unit_fingerprint(sha256: str, prior_settings: Any, latent_scale: float | None) -> str:
    """Unit ``prior``: the file's content, its ``[prior]`` settings and ``[generation] latent_scale``."""
    return fingerprint("prior", sha256, asdict(prior_settings), latent_scale)


def prior_source_fingerprint(sha256: str, decoder: str) -> str:
    """What copies sampled from the prior depend on: the file's content and its decoder."""
    return fingerprint("prior", sha256, decoder)


def augment_fingerprint(vae_fp: str, generation: Any) -> str:
    """Unit ``augment/<decoder>[/s<seed>]`` of a self-trained VAE: the VAE and the generation settings
    (``times``, ``seed`` already those of this unit)."""
    return fingerprint("augment", vae_fp, asdict(generation))


def prior_augment_fingerprint(prior_fp: str, data_fp: str, generation: Any) -> str:
    """Unit ``augment/prior-<decoder>[/s<seed>]``: the prior (:func:`prior_source_fingerprint`), the
    clips it is sampled around and the generation settings."""
    return fingerprint("augment", prior_fp, data_fp, asdict(generation))


def physics_fingerprint(kinematic_fp: str, physics_settings: Any) -> str:
    """Unit ``physics/<tag>[/s<seed>]``: the kinematic copies and the ``[physics]`` settings
    (a field added later is left out while it has the value every earlier unit was made with,
    :data:`~poseaug_stream.augment.physics.config.FIELDS_ADDED_LATER`)."""
    settings = {k: v for k, v in physics_settings.to_dict().items()
                if k not in FIELDS_ADDED_LATER or v != FIELDS_ADDED_LATER[k]}
    return fingerprint("physics", kinematic_fp, settings)


def imu_fingerprint(stage_fp: str) -> str:
    """Unit ``imu/<stage key>``: the copies it measures (version 1 of the measurement)."""
    return fingerprint("imu", stage_fp, 1)


def trainset_fingerprint(data_fp: str, source_fp: str | None, factor: int) -> str:
    """A variant's training set: the basic set, its copies (None: no copies) and how many per clip."""
    return fingerprint("trainset", data_fp, source_fp, factor)


def run_fingerprint(trainset_fp: str, train_config: Any, test_imu_noise: str, test_noise_seed: int) -> str:
    """Unit ``run/<variant>/s<seed>``: the training set, the TransPose settings (``threads`` left
    out: it changes no result) and the fixed test-side IMU draw."""
    settings = {k: v for k, v in train_config.as_json().items() if k != "threads"}
    return fingerprint("run", trainset_fp, settings, test_imu_noise, test_noise_seed)


def dip_fingerprint(run_fp: str | None, dip_dir: str) -> str:
    """Unit ``dip/<variant>/s<seed>``: the run's model and the DIP-IMU folder (resolved path)."""
    return fingerprint("dip", run_fp, dip_dir)


def reference_fingerprint(model_fp: str, data_fp: str, test_imu_noise: str, test_noise_seed: int) -> str:
    """Unit ``reference/s<seed>`` of a basic set's study: the reference run and this study's test set."""
    return fingerprint("reference", model_fp, data_fp, test_imu_noise, test_noise_seed)
