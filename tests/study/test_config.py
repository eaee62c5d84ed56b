"""The study config: the shipped file and its quick profile parse; every error names the file and key."""

from __future__ import annotations

from pathlib import Path

import pytest

from poseaug_stream.study.config import load_config, parse_config, slugify
from poseaug_stream.errors import InputError

REPO = Path(__file__).resolve().parents[2]
SHIPPED = REPO / "examples" / "experiment_bandai.toml"


def _raw(**over):
    raw = {"data": {"kind": "generated", "minutes": 1.0},
           "arms": [{"name": "NoAug", "kind": "noaug"}, {"name": "PoseAugment", "kind": "poseaug", "times": [2, 1]}]}
    raw.update(over)
    return raw


def test_shipped_config_and_its_quick_profile():
    full = load_config(SHIPPED)
    assert [a.name for a in full.arms] == ["NoAug", "Jitter", "PoseAugment", "Ours-opt", "MVAE+opt"]
    assert full.baseline.name == "NoAug" and full.profile == "full"
    assert full.data.kind == "bandai" and Path(full.data.bandai_dir).is_absolute()
    assert full.arm("PoseAugment").times == (1, 2, 3, 4)
    assert full.arm("Ours-opt").physics is False and full.arm("MVAE+opt").decoder == "mvae"
    assert full.arm("Jitter").sigma == pytest.approx(0.05)
    assert full.transpose.variant == "online" and full.budget == "updates"
    quick = load_config(SHIPPED, quick=True)
    assert quick.profile == "quick" and quick.data.kind == "generated"
    assert quick.transpose.epochs < full.transpose.epochs and quick.vae.epochs < full.vae.epochs
    assert [a.name for a in quick.arms] == [a.name for a in full.arms]  # the same arms, tiny budgets
    assert quick.transpose.batch_size == full.transpose.batch_size  # untouched keys survive the merge


def test_parse_sorts_factors_and_fills_defaults(tmp_path):
    cfg = parse_config(_raw(), tmp_path / "s.toml")
    assert cfg.arm("PoseAugment").times == (1, 2) and cfg.arm("PoseAugment").decoder == "poseaugment"
    assert cfg.study.seeds == (0, 1, 2) and cfg.per_seed_augmentation is False
    assert slugify("MVAE+opt") == "mvae-opt"


@pytest.mark.parametrize("raw, key", [
    (_raw(data={"kind": "generated", "minutes": 1.0, "colour": 1}), "data.colour"),
    (_raw(transpose={"epochs": 0}), "transpose"),
    (_raw(transpose={"seed": 3}), "transpose.seed"),
    (_raw(transpose={"budget": "forever"}), "transpose.budget"),
    (_raw(generation={"times": 3}), "generation.times"),
    (_raw(generation={"per_seed": "yes"}), "generation.per_seed"),
    (_raw(physics={"kp_theta": -1.0}), "physics"),
    (_raw(vae={"epochs": -2}), "vae"),
    (_raw(study={"seeds": []}), "study"),
    (_raw(study={"metrics": ["pos_cm", "speed"]}), "study"),
    (_raw(data={"kind": "bandai", "bandai_dir": "x"}), "data"),
    (_raw(data={"kind": "bandai", "bandai_dir": "x", "contents": ["walk"], "train_styles": ["a"],
                "test_styles": ["a"]}), "data"),
    (_raw(arms=[{"name": "A", "kind": "poseaug", "times": [1]}]), "arms"),
    (_raw(arms=[{"name": "A", "kind": "noaug"}, {"name": "a", "kind": "noaug"}]), "arms"),
    (_raw(arms=[{"name": "A", "kind": "noaug"}, {"name": "J", "kind": "jitter"}]), "arms[1] (J)"),
    (_raw(arms=[{"name": "A", "kind": "noaug"}, {"name": "J", "kind": "jitter", "sigma": 0.1, "times": [1]}]),
     "arms[1] (J)"),
    (_raw(arms=[{"name": "A", "kind": "noaug"}, {"name": "P", "kind": "poseaug", "times": [0]}]), "arms[1] (P)"),
    (_raw(arms=[{"name": "A", "kind": "noaug"}, {"name": "P", "kind": "poseaug", "times": [1], "decoder": "gan"}]),
     "arms[1] (P)"),
    (_raw(arms=[{"name": "A", "kind": "noaug"}, {"kind": "jitter", "sigma": 0.1}]), "arms[1]"),
    (_raw(arms=[]), "arms"),
    (_raw(extra={}), "extra"),
])
def test_errors_name_the_file_and_the_key(tmp_path, raw, key):
    with pytest.raises(InputError) as info:
        parse_config(raw, tmp_path / "study.toml")
    assert info.value.source == str(tmp_path / "study.toml")
    assert info.value.field == key, str(info.value)


def test_file_errors(tmp_path):
    with pytest.raises(InputError, match="no such config file"):
        load_config(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[study\nname = 1\n")
    with pytest.raises(InputError, match="not valid TOML"):
        load_config(bad)
    noquick = tmp_path / "noquick.toml"
    noquick.write_text('[data]\nkind = "generated"\n[[arms]]\nname = "N"\nkind = "noaug"\n')
    assert load_config(noquick).data.kind == "generated"
    with pytest.raises(InputError) as info:
        load_config(noquick, quick=True)
    assert info.value.field == "quick"


def test_relative_paths_are_relative_to_the_config_file(tmp_path):
    cfg = parse_config(_raw(data={"kind": "dataset", "path": "sets/basic"}), tmp_path / "conf" / "s.toml")
    assert cfg.data.path == str((tmp_path / "conf" / "sets" / "basic").resolve())


def test_named_profiles_merge_and_errors_name_them(tmp_path):
    long = load_config(SHIPPED, profile="long")
    full = load_config(SHIPPED)
    assert long.profile == "long" and long.study.seeds == (0,)
    assert long.transpose.epochs == 3 * full.transpose.epochs and long.transpose.batch_size == full.transpose.batch_size
    assert [a.name for a in long.arms] == ["NoAug", "PoseAugment"] and long.arm("PoseAugment").times == (4,)
    assert long.data == full.data and long.vae == full.vae  # the same basic set and stage 1
    with pytest.raises(InputError, match=r"profiles\.nope.*it has: quick, diverse, long"):
        load_config(SHIPPED, profile="nope")
    with pytest.raises(InputError, match="exclude each other"):
        load_config(SHIPPED, quick=True, profile="long")
    bad = tmp_path / "bad.toml"
    bad.write_text('[data]\nkind = "generated"\n[[arms]]\nname = "N"\nkind = "noaug"\n'
                   '[profiles.x]\nstudy = { seeds = [1] }\nextra = { a = 1 }\n')
    with pytest.raises(InputError, match=r"profiles\.x\.extra.*unknown table"):
        load_config(bad, profile="x")
    assert load_config(bad).study.seeds == (0, 1, 2)  # profiles do nothing unless chosen


def test_the_prior_controls_profiles_give_noaug_the_4x_arm_s_updates():
    """examples/experiment_bandai_prior_controls.toml: more-updates' 4x arm (epochs budget, 5x data)
    and noaug-more-updates' NoAug (updates budget, 500 epochs) train the same number of updates."""
    path = REPO / "examples" / "experiment_bandai_prior_controls.toml"
    base = load_config(path)
    more = load_config(path, profile="more-updates")
    noaug = load_config(path, profile="noaug-more-updates")
    assert [a.name for a in base.arms] == ["NoAug", "PoseAugment"] and base.budget == "updates"
    assert more.budget == "epochs" and more.arm("PoseAugment").times == (4,)
    assert [a.name for a in noaug.arms] == ["NoAug"] and noaug.budget == "updates"
    # updates in units of one pass over the basic set: (1 + 4 copies) x 100 epochs = 1 x 500 epochs
    assert (1 + more.arm("PoseAugment").times[0]) * more.transpose.epochs == noaug.transpose.epochs == 500
    assert noaug.study.seeds == more.study.seeds == base.study.seeds
    for cfg in (more, noaug):  # everything else as the base study
        assert cfg.data == base.data and cfg.transpose.batch_size == base.transpose.batch_size
