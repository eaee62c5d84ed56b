"""Unit fingerprints are a file format: a results folder resumes only if its settings hash as before.

The values below were computed by the code before the study moved from ``mocap/experiment/`` to
``study/`` (and ``StudyRunner`` was split); a refactor that changes one would retrain that unit
and everything after it in every existing results folder. The committed study
(``benchmarks/results/experiment_bandai``) is checked the same way: every fingerprint in its
``state.json`` recomputed from its config.

Physics settings are hashed as ``PhysicsConfig.to_dict()``: a field added to it changes the
physics fingerprint of every existing study (and of every run on physics copies). The pinned
values use the physics settings as the committed study recorded them (``results.json``), so they
test how the study composes fingerprints; :func:`test_todays_physics_settings_hash_as_the_committed_study`
says whether today's ``PhysicsConfig`` still hashes as those.
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pytest

from poseaug_stream.study import fingerprints as fps
from poseaug_stream.study.arms import decoder_times, mocap_config, plan_variants
from poseaug_stream.study.config import load_config, parse_config
from poseaug_stream.study.prior import PriorSettings
from poseaug_stream.study.suite import load_suite

REPO = Path(__file__).resolve().parents[2]
COMMITTED = REPO / "benchmarks" / "results" / "experiment_bandai"
COMMITTED_CONFIG = json.loads((COMMITTED / "results.json").read_text(encoding="utf-8"))["config"]


class RecordedPhysics:
    """Physics settings as a results file recorded them (what :func:`~poseaug_stream.study.fingerprints.physics_fingerprint` hashes)."""

    def __init__(self, settings: dict):
        self.settings = settings

    def to_dict(self) -> dict:
        return dict(self.settings)


# PhysicsConfig().to_dict() before qp_solver was added (commit e15b145), as the committed study ran
PHYSICS_BEFORE = RecordedPhysics(COMMITTED_CONFIG["physics"])

RAW = {
    "study": {"name": "fixed", "seeds": [0, 1], "threads": 1, "metrics": ["pos_cm", "ang_deg"]},
    "data": {"kind": "dataset", "path": "/data/basic"},
    "vae": {"epochs": 3, "batch_size": 8, "warmup_steps": 0},
    "generation": {"window": 60},
    "transpose": {"epochs": 4, "batch_size": 4, "window": 60, "hidden": [16, 8, 16, 8, 16], "budget": "epochs"},
    "arms": [{"name": "NoAug", "kind": "noaug"}, {"name": "Jitter", "kind": "jitter", "sigma": 0.05},
             {"name": "PoseAugment", "kind": "poseaug", "times": [1, 2]},
             {"name": "Ours-opt", "kind": "poseaug", "times": [2], "physics": False}],
}

# computed with the pre-move runner.py (poseaug_stream.mocap.experiment) for RAW, basic frames 1000,
# training frames 1000 * (factor + 1), DIP folder /data/dip
PINNED = {
    "data": "1ecd6b32c4c84078", "data@v": "e2d4d37fd90202b6", "prior": "de59c80fad21ff5a",
    "prior-source": "d968818ae40a32dc", "augment/prior-poseaugment": "7a36e4de0e490581",
    "vae/poseaugment": "be09dd845fe89113", "augment/poseaugment": "d40ddf1408303433",
    "imu/augment/poseaugment": "0ea3605779c9fcf8", "physics/poseaugment": "c03637570a20e840",
    "imu/physics/poseaugment": "cbfa79fc3799af8d",
    "run/noaug/s0": "e0def1a15501068a", "dip/noaug/s0": "573d24e46901a7a3",
    "run/jitter/s0": "7a0d428cc9f91815", "dip/jitter/s0": "6da4e707ead77e44",
    "run/poseaugment-1x/s0": "a31555ef9cac3f29", "dip/poseaugment-1x/s0": "1edcf0064e480fe6",
    "run/poseaugment-2x/s0": "466a2be543d842ea", "dip/poseaugment-2x/s0": "f799e5de55b957db",
    "run/ours-opt-2x/s0": "cb5025982cf2f640", "dip/ours-opt-2x/s0": "7e945c83cbbee146",
    "run/noaug/s1": "66d8139861e977e3", "dip/noaug/s1": "2f33d625968ad79e",
    "run/jitter/s1": "c36b854782ca24d9", "dip/jitter/s1": "60cc1d3c849333d4",
    "run/poseaugment-1x/s1": "434bfe91e87726da", "dip/poseaugment-1x/s1": "9d966b803d1aad39",
    "run/poseaugment-2x/s1": "44b0e9620d7f7643", "dip/poseaugment-2x/s1": "551755c79d545cdc",
    "run/ours-opt-2x/s1": "480dff17138b96b8", "dip/ours-opt-2x/s1": "3b2cf7b40c32c215",
}


def study_fingerprints(cfg, basic_frames: int, train_frames, dip_dir: str | None = None,
                       physics=PHYSICS_BEFORE) -> dict[str, str]:
    """Every self-trained-VAE unit's fingerprint, composed as :class:`~poseaug_stream.study.scheduler.StudyRunner`
    composes them (one augmentation shared by the seeds); ``train_frames(variant, seed)`` -> the run's
    training frames, or None to leave the run out; ``physics``: the physics settings hashed."""
    out = {"data": fps.data_fingerprint(cfg.data)}
    times = decoder_times(cfg)
    sources: dict = {}
    for v in plan_variants(cfg):
        s = v.source
        if s is None or s in sources:
            continue
        gen = replace(cfg.generation, times=times[s.tag], seed=cfg.generation.seed)
        out[f"vae/{s.decoder}"] = fps.vae_fingerprint(out["data"], cfg.vae, s.decoder)
        kin = out[f"augment/{s.tag}"] = fps.augment_fingerprint(out[f"vae/{s.decoder}"], gen)
        out[f"imu/augment/{s.tag}"] = fps.imu_fingerprint(kin)
        sources[s] = kin
        if s.physics:
            phys = out[f"physics/{s.tag}"] = fps.physics_fingerprint(kin, physics)
            out[f"imu/physics/{s.tag}"] = fps.imu_fingerprint(phys)
            sources[s] = phys
    for seed in cfg.study.seeds:
        for v in plan_variants(cfg):
            frames = train_frames(v, seed)
            if frames is None:
                continue
            ts = fps.trainset_fingerprint(out["data"], None if v.source is None else sources[v.source], v.factor)
            run = mocap_config(cfg, v, seed, basic_frames, frames)
            key = f"run/{v.key}/s{seed}"
            out[key] = fps.run_fingerprint(ts, run, cfg.data.test_imu_noise, cfg.data.test_noise_seed)
            if dip_dir is not None:
                out[f"dip/{v.key}/s{seed}"] = fps.dip_fingerprint(out[key], dip_dir)
    return out


def test_fingerprints_of_a_fixed_config_are_as_before_the_move():
    cfg = parse_config(RAW, Path("/configs/fixed.toml"))
    got = study_fingerprints(cfg, 1000, lambda v, seed: 1000 * (v.factor + 1), "/data/dip")
    got["data@v"] = fps.data_fingerprint(cfg.data, "corpus-version-1")
    prior = PriorSettings(file="/models/prior.pt")
    got["prior"] = fps.prior_unit_fingerprint("ab" * 32, prior, cfg.generation.latent_scale)
    got["prior-source"] = fps.prior_source_fingerprint("ab" * 32, "poseaugment")
    gen = replace(cfg.generation, times=2, seed=cfg.generation.seed, latent_scale=0.7)
    got["augment/prior-poseaugment"] = fps.prior_augment_fingerprint(got["prior-source"], got["data"], gen)
    assert got == PINNED


def test_reference_and_corpus_fingerprints_are_as_before_the_move():
    assert fps.reference_fingerprint("0123456789abcdef", "1ecd6b32c4c84078", "realistic", 0) == "a7211d93b87dc865"
    assert fps.fingerprint("corpus", [("a/b.bvh", 10)], {"x": 1}, {"fps": 60.0}) == "b965fa8f8006ce72"


def test_a_fingerprint_changes_with_any_setting():
    cfg = parse_config(RAW, Path("/configs/fixed.toml"))
    other = parse_config({**RAW, "vae": {**RAW["vae"], "epochs": 4}}, Path("/configs/fixed.toml"))
    data = fps.data_fingerprint(cfg.data)
    assert fps.vae_fingerprint(data, other.vae, "poseaugment") != PINNED["vae/poseaugment"]
    assert fps.vae_fingerprint(data, cfg.vae, "mvae") != PINNED["vae/poseaugment"]
    assert len(data) == 16 and int(data, 16) >= 0


def test_the_committed_study_resumes_without_retraining():
    """Every unit of the committed self-trained study keeps its fingerprint: a rerun trains nothing."""
    state = json.loads((COMMITTED / "state.json").read_text(encoding="utf-8"))
    units = state["units"]
    ran_with = COMMITTED_CONFIG["data"]
    cfg = load_config(REPO / "examples" / "experiment_bandai.toml")
    # the data folder is resolved against the config's place; the fingerprints name the one it ran with
    cfg = replace(cfg, data=replace(cfg.data, bandai_dir=ran_with["bandai_dir"]))

    def train_frames(v, seed):
        rec = units.get(f"run/{v.key}/s{seed}")
        return rec["result"]["trainset"]["train_frames"] if rec and rec.get("result") else None

    got = study_fingerprints(cfg, units["data"]["result"]["splits"]["train"]["frames"], train_frames)
    recorded = {k: rec["fingerprint"] for k, rec in units.items()}
    if set(recorded) != set(got):
        pytest.fail(f"units differ: recorded only {sorted(set(recorded) - set(got))}, "
                    f"computed only {sorted(set(got) - set(recorded))}")
    assert len(got) == 35
    assert {k: v for k, v in got.items() if recorded[k] != v} == {}


def test_todays_physics_settings_hash_as_the_committed_study():
    # The committed studies pin qp_solver = "proxqp" (the solver they ran with); the field, added
    # later, is hashed only for other solvers, so their units stay done.
    cfg = load_config(REPO / "examples" / "experiment_bandai.toml")
    assert cfg.physics.qp_solver == "proxqp"
    assert fps.physics_fingerprint("k", cfg.physics) == fps.physics_fingerprint("k", PHYSICS_BEFORE)
    prior = load_suite(REPO / "examples" / "experiment_bandai_prior.toml").base
    assert prior.physics.qp_solver == "proxqp"
    assert fps.physics_fingerprint("k", prior.physics) == fps.physics_fingerprint("k", PHYSICS_BEFORE)


def test_another_solver_is_another_physics_unit():
    cfg = load_config(REPO / "examples" / "experiment_bandai.toml")
    daqp = replace(cfg.physics, qp_solver="daqp")
    assert fps.physics_fingerprint("k", daqp) != fps.physics_fingerprint("k", cfg.physics)
