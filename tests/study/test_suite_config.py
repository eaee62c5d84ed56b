"""The new config keys: an arm's VAE condition, IMU noise and compare_to, [prior], [[basic_sets]]
and [reference]; the shipped prior study and its quick profile. Every error names the file and key."""

from __future__ import annotations

from pathlib import Path

import pytest

from poseaug_stream.errors import InputError
from poseaug_stream.study.arms import (
    Source, Variant, decoder_times, mocap_config, parse_source_tag, physics_decoders, plan_variants,
)
from poseaug_stream.study.config import parse_config
from poseaug_stream.study.suite import load_any, load_suite, parse_suite

REPO = Path(__file__).resolve().parents[2]
SHIPPED = REPO / "examples" / "experiment_bandai_prior.toml"
PRIOR = REPO / "models" / "motion_prior_bandai_ds2.pt"
DS2_CORPUS = REPO / "examples" / "corpus_bandai_ds2.toml"

NOAUG = {"name": "NoAug", "kind": "noaug"}
JITTER = {"name": "Jitter", "kind": "jitter", "sigma": 0.05}
PA = {"name": "PA", "kind": "poseaug", "times": [2], "vae": "prior"}
NN = {"name": "NoAug nn", "kind": "noaug", "imu_noise": "none"}
PA_NN = {"name": "PA nn", "kind": "poseaug", "times": [2], "vae": "prior", "imu_noise": "none", "compare_to": "NoAug nn"}


@pytest.fixture
def prior_file(tmp_path) -> Path:
    path = tmp_path / "prior.pt"
    path.write_bytes(b"parsing checks only that it exists")
    return path


def _raw(prior_file, arms=None, **over):
    raw = {"data": {"kind": "generated", "minutes": 1.0}, "transpose": {"imu_noise": "realistic"},
           "prior": {"file": str(prior_file)}, "arms": arms or [NOAUG, JITTER, PA, NN, PA_NN]}
    raw.update(over)
    return raw


def test_arm_conditions_noise_and_comparisons(tmp_path, prior_file):
    cfg = parse_config(_raw(prior_file, arms=[NOAUG, JITTER, PA, {"name": "Self", "kind": "poseaug", "times": [4]},
                                              NN, PA_NN]), tmp_path / "s.toml")
    assert cfg.baseline.name == "NoAug" and cfg.arm("Self").vae == "self" and cfg.arm("PA").vae == "prior"
    assert cfg.compare_to(cfg.baseline) is None
    assert cfg.compare_to(cfg.arm("PA")).name == "NoAug" and cfg.compare_to(cfg.arm("NoAug nn")).name == "NoAug"
    assert cfg.compare_to(cfg.arm("PA nn")).name == "NoAug nn"
    assert cfg.imu_noise(cfg.arm("PA")) == "realistic" and cfg.imu_noise(cfg.arm("PA nn")) == "none"
    assert cfg.prior.file == str(prior_file) and cfg.prior.latent_scale is None
    # the runs get their arm's IMU noise; the variants keep config order after the baseline
    v = next(v for v in plan_variants(cfg) if v.arm.name == "PA nn")
    assert mocap_config(cfg, v, 0, 100, 300).imu_noise == "none"
    assert mocap_config(cfg, Variant(cfg.arm("Jitter"), 0), 0, 100, 100).imu_noise == "realistic"
    assert [v.key for v in plan_variants(cfg)] == ["noaug", "jitter", "pa-2x", "self-4x", "noaug-nn", "pa-nn-2x"]
    # prior and self copies are separate sources with their own folders and units
    assert decoder_times(cfg) == {"prior-poseaugment": 2, "poseaugment": 4}
    assert physics_decoders(cfg) == ["poseaugment", "prior-poseaugment"]
    assert Source("poseaugment", True).key == "poseaugment-physics"  # the self source keeps today's names
    assert Source("mvae", False, "prior").key == "prior-mvae-kinematic"
    assert parse_source_tag("prior-mvae") == ("prior", "mvae") and parse_source_tag("mvae") == ("self", "mvae")


@pytest.mark.parametrize("arms, key, reason", [
    ([NOAUG, {**PA, "vae": "pretrained"}], "arms[1] (PA)", "vae must be one of"),
    ([NOAUG, {**JITTER, "vae": "prior"}], "arms[1] (Jitter)", "vae applies to kind = 'poseaug' only"),
    ([NOAUG, {**PA, "imu_noise": "loud"}], "arms[1] (PA)", "imu_noise must be one of"),
    ([NOAUG, {**PA, "compare_to": "Nope"}], "arms[1] (PA)", "'Nope' is not an arm of this study"),
    ([NOAUG, JITTER, {**PA, "compare_to": "Jitter"}], "arms[2] (PA)", "must name a noaug arm; 'Jitter' is 'jitter'"),
    ([{**NOAUG, "compare_to": "NoAug nn"}, NN], "arms[0] (NoAug)", "the baseline (the first noaug arm) compares to nothing"),
    ([NOAUG, NN, {**NN, "name": "N3", "compare_to": "NoAug nn"}], "arms[2] (N3)", "compares to the baseline 'NoAug' only"),
    ([NOAUG, {**NN, "compare_to": "NoAug nn"}], "arms[1] (NoAug nn)", "names the arm itself"),
    ([JITTER, PA], "arms", "at least one arm of kind 'noaug'"),
])
def test_arm_errors_name_the_arm(tmp_path, prior_file, arms, key, reason):
    with pytest.raises(InputError) as info:
        parse_config(_raw(prior_file, arms=arms), tmp_path / "s.toml")
    assert info.value.source == str(tmp_path / "s.toml") and info.value.field == key, str(info.value)
    assert reason in info.value.reason


def test_prior_table_errors(tmp_path, prior_file):
    src = tmp_path / "conf" / "s.toml"
    with pytest.raises(InputError) as info:
        parse_config(_raw(prior_file, prior={"file": "../models/nope.pt"}), src)
    assert info.value.field == "prior.file" and str((tmp_path / "models" / "nope.pt")) in info.value.reason
    with pytest.raises(InputError) as info:
        parse_config(_raw(prior_file, prior={"latent_scale": 2.0}), src)
    assert info.value.field == "prior.file" and "required" in info.value.reason
    with pytest.raises(InputError) as info:
        parse_config(_raw(prior_file, prior={"file": str(prior_file), "latent_scale": 0}), src)
    assert info.value.field == "prior" and "latent_scale" in info.value.reason
    with pytest.raises(InputError) as info:
        parse_config(_raw(prior_file, prior={"file": str(prior_file), "scale": 1}), src)
    assert info.value.field == "prior.scale"
    raw = _raw(prior_file)
    del raw["prior"]
    with pytest.raises(InputError) as info:  # a prior arm needs the table
        parse_config(raw, src)
    assert info.value.field == "arms[2] (PA)" and "needs a [prior] table" in info.value.reason
    # relative to the config file
    (tmp_path / "models").mkdir()
    (tmp_path / "models" / "p.pt").write_bytes(b"x")
    assert parse_config(_raw(prior_file, prior={"file": "../models/p.pt"}), src).prior.file == \
        str((tmp_path / "models" / "p.pt").resolve())


def _suite_raw(prior_file, **over):
    raw = _raw(prior_file, data={"kind": "bandai", "bandai_dir": "ds1", "contents": ["walk"],
                                 "train_styles": ["normal", "happy"], "val_styles": ["proud"]},
               study={"name": "S", "seeds": [0, 1]})
    raw["basic_sets"] = [{"name": "first"},
                         {"name": "Second set", "data": {"contents": ["run", "bow"]}, "arms": ["NoAug", "PA"]},
                         {"name": "small", "data": {"train_styles": ["normal"]}, "arms": ["NoAug", "Jitter"]}]
    raw["reference"] = {"corpus": str(DS2_CORPUS), "epochs": 3}
    raw.update(over)
    return raw


def test_basic_sets_merge_over_data_and_take_arm_subsets(tmp_path, prior_file):
    suite = parse_suite(_suite_raw(prior_file), tmp_path / "s.toml")
    assert [s.slug for s in suite.sets] == ["first", "second-set", "small"] and suite.name == "S"
    first, second, small = (s.config for s in suite.sets)
    assert first.data.contents == ("walk",) and first.data.train_styles == ("normal", "happy")
    assert second.data.contents == ("run", "bow") and second.data.train_styles == ("normal", "happy")
    assert second.data.val_styles == ("proud",) and small.data.train_styles == ("normal",)
    assert first.data.bandai_dir == second.data.bandai_dir == str((tmp_path / "ds1").resolve())
    assert [a.name for a in first.arms] == ["NoAug", "Jitter", "PA", "NoAug nn", "PA nn"]
    assert [a.name for a in second.arms] == ["NoAug", "PA"] and [a.name for a in small.arms] == ["NoAug", "Jitter"]
    assert first.study.name == "S, basic set first" and second.basic_set == "Second set"
    assert second.study.seeds == (0, 1) and second.prior == first.prior  # everything else is shared
    ref = suite.reference
    assert (ref.epochs, ref.seeds, ref.name, ref.source) == (3, (0,), "bandai_ds2", "")  # name: the corpus's
    assert first.reference == ref


@pytest.mark.parametrize("change, key, reason", [
    (lambda r: r["basic_sets"][1].update(arms=["NoAug", "Nope"]), "basic_sets[1] (Second set).arms", "no arm named 'Nope'"),
    (lambda r: r["basic_sets"][1].update(arms=["Jitter", "PA"]), "basic_sets[1] (Second set).arms", "at least one arm of kind 'noaug'"),
    (lambda r: r["basic_sets"][1].update(arms=["NoAug", "PA nn"]), "basic_sets[1] (Second set).arms",
     "PA nn: compare_to 'NoAug nn' is not an arm of this study"),
    (lambda r: r["basic_sets"][1].update(data={"contents": "run", "colour": 1}), "basic_sets[1] (Second set).data.colour",
     "unknown setting"),
    (lambda r: r["basic_sets"][1].update(data={"train_styles": ["proud"]}), "basic_sets[1] (Second set).data",
     "a style is in two of train/val/test styles"),
    (lambda r: r["basic_sets"][2].update(name="FIRST"), "basic_sets[2] (FIRST).name", "'first' is taken (by 'first')"),
    (lambda r: r["basic_sets"][2].update(name="Reference"), "basic_sets[2] (Reference).name", "taken (by the reference)"),
    (lambda r: r["basic_sets"][0].pop("name"), "basic_sets[0].name", "required"),
    (lambda r: r["basic_sets"][0].update(epochs=3), "basic_sets[0] (first).epochs", "unknown key"),
    (lambda r: r.update(basic_sets=[]), "basic_sets", "at least one"),
    (lambda r: r["reference"].update(corpus="missing.toml"), "reference.corpus", "no such corpus config"),
    (lambda r: r["reference"].pop("epochs"), "reference.epochs", "required"),
    (lambda r: r["reference"].update(epochs=0), "reference", "epochs must be a positive integer"),
    (lambda r: r["reference"].update(seeds=[]), "reference", "seeds must not be empty"),
])
def test_suite_errors_name_the_key(tmp_path, prior_file, change, key, reason):
    raw = _suite_raw(prior_file)
    change(raw)
    with pytest.raises(InputError) as info:
        parse_suite(raw, tmp_path / "s.toml")
    assert info.value.field == key, str(info.value)
    assert reason in info.value.reason


def test_a_single_study_reader_refuses_suite_tables(tmp_path, prior_file):
    with pytest.raises(InputError) as info:
        parse_config(_suite_raw(prior_file), tmp_path / "s.toml")
    assert info.value.field == "basic_sets"
    raw = _suite_raw(prior_file)
    del raw["basic_sets"]
    with pytest.raises(InputError) as info:
        parse_config(raw, tmp_path / "s.toml")
    assert info.value.field == "reference" and "needs [[basic_sets]]" in info.value.reason


def test_shipped_prior_study_and_its_quick_profile():
    full = load_any(SHIPPED)
    assert [s.name for s in full.sets] == ["locomotion/gesture", "other contents", "small (~1 min)"]
    first, other, small = (s.config for s in full.sets)
    assert first.prior.file == str(PRIOR) and first.prior.latent_scale is None  # the file's recommended 4.0
    assert [a.name for a in first.arms] == ["NoAug", "Jitter", "PoseAugment", "PoseAugment (self)", "Ours-opt",
                                            "NoAug (no sensor noise)", "PoseAugment (no sensor noise)"]
    assert first.arm("PoseAugment").times == (1, 2, 4) and first.arm("PoseAugment").vae == "prior"
    assert first.arm("PoseAugment (self)").vae == "self" and first.arm("Ours-opt").physics is False
    assert first.compare_to(first.arm("PoseAugment (no sensor noise)")).name == "NoAug (no sensor noise)"
    assert first.imu_noise(first.arm("NoAug (no sensor noise)")) == "none"
    for cfg in (other, small):  # the no-sensor-noise pair runs on the first set only
        assert [a.name for a in cfg.arms] == ["NoAug", "Jitter", "PoseAugment", "PoseAugment (self)", "Ours-opt"]
    assert other.data.contents == ("dash", "guide", "byebye", "walk-left", "walk-right")
    assert small.data.train_styles == ("normal", "happy") and small.data.contents == first.data.contents
    assert {c.data.val_styles for c in (first, other, small)} == {("proud",)}
    assert (first.study.seeds, first.study.jobs, first.study.threads) == ((0, 1, 2), 2, 1)
    tp = first.transpose
    assert (tp.epochs, tp.batch_size, tp.window, tp.imu_noise, first.budget) == (100, 8, 200, "realistic", "updates")
    assert first.vae.epochs == 40 and first.generation.latent_scale == 1.5
    assert full.reference.corpus == str(DS2_CORPUS) and (full.reference.epochs, full.reference.seeds) == (8, (0,))
    assert full.reference.name == "dataset-2"

    quick = load_suite(SHIPPED, quick=True)  # every new path: prior, self, two sets, the reference
    assert quick.profile == "quick" and len(quick.sets) == 2
    assert {c.config.data.kind for c in quick.sets} == {"generated"}
    assert {a.vae for s in quick.sets for a in s.config.arms if a.kind == "poseaug"} == {"prior", "self"}
    assert quick.sets[0].config.arm("PoseAugment (no sensor noise)").compare_to == "NoAug (no sensor noise)"
    assert quick.reference.source.endswith("shared/mocap/cmu_cgspeed") and quick.reference.epochs == 1
    assert quick.base.transpose.epochs < first.transpose.epochs


def test_cli_corpus_source_errors(tmp_path, capsys):
    from poseaug_stream.cli import main

    single = REPO / "examples" / "experiment_bandai.toml"
    assert main(["experiment", "run", str(single), "-o", str(tmp_path / "o"), "--corpus-source", str(tmp_path)]) == 2
    assert "--corpus-source: only a suite ([[basic_sets]] and [reference]) trains a reference" in capsys.readouterr().err
    missing = tmp_path / "no_ds2"
    assert main(["experiment", "run", str(SHIPPED), "-o", str(tmp_path / "o"), "--corpus-source", str(missing)]) == 2
    err = capsys.readouterr().err
    assert f"{missing}: --corpus-source: no such folder" in err and len(err.strip().splitlines()) == 1
