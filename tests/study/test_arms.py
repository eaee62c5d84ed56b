"""Arm builders on tiny data: the variants, their training sets, the budget, the Bandai selection."""

from __future__ import annotations

from pathlib import Path

import pytest

from poseaug_stream.study.arms import (
    StudyError, Variant, build_trainset, copy_path, decoder_times, mocap_config, physics_decoders, plan_variants,
    run_epochs,
)
from poseaug_stream.study.config import ArmConfig, DataSettings, parse_config
from poseaug_stream.study.data import parse_bandai_name, select_bandai_clips
from poseaug_stream.data.dataset import load_dataset
from poseaug_stream.data.motion import load_motion, save_motion
from poseaug_stream.errors import InputError
from tests.mocap.helpers import write_swing_dataset

ARMS = [{"name": "NoAug", "kind": "noaug"}, {"name": "Jitter", "kind": "jitter", "sigma": 0.05},
        {"name": "PoseAugment", "kind": "poseaug", "times": [1, 2]},
        {"name": "Ours-opt", "kind": "poseaug", "times": [2], "physics": False},
        {"name": "MVAE+opt", "kind": "poseaug", "times": [3], "decoder": "mvae"}]


def _config(tmp_path, **transpose):
    return parse_config({"data": {"kind": "generated"}, "arms": ARMS, "transpose": {"epochs": 12, **transpose}},
                        tmp_path / "s.toml")


def test_variants_sources_and_copies_per_decoder(tmp_path):
    cfg = _config(tmp_path)
    variants = plan_variants(cfg)
    assert [v.key for v in variants] == ["noaug", "jitter", "poseaugment-1x", "poseaugment-2x", "ours-opt-2x",
                                         "mvae-opt-3x"]
    assert [v.label for v in variants][-1] == "MVAE+opt 3x"
    assert variants[0].source is None and variants[1].source is None
    assert variants[4].source.key == "poseaugment-kinematic" and variants[5].source.key == "mvae-physics"
    assert decoder_times(cfg) == {"poseaugment": 2, "mvae": 3}
    assert physics_decoders(cfg) == ["mvae", "poseaugment"]


def test_budget_and_run_settings(tmp_path):
    cfg = _config(tmp_path)
    v = Variant(cfg.arm("Jitter"), 0)
    tc = mocap_config(cfg, v, seed=3, basic_frames=100, train_frames=100)
    assert (tc.seed, tc.jitter, tc.epochs, tc.threads) == (3, 0.05, 12, cfg.study.threads)
    assert run_epochs(cfg, 100, 300) == 12  # "epochs": the paper's protocol
    upd = _config(tmp_path, budget="updates")
    assert run_epochs(upd, 100, 100) == 12 and run_epochs(upd, 100, 300) == 4 and run_epochs(upd, 100, 5000) == 1
    assert mocap_config(upd, Variant(upd.arm("NoAug"), 0), 0, 100, 100).jitter == 0.0


@pytest.fixture
def basic(tmp_path):
    return load_dataset(write_swing_dataset(tmp_path / "basic", n=6, seconds=1.0, split=(0.5, 0.25, 0.25)))


def _write_copies(basic, out: Path, times: int) -> Path:
    for clip in basic.files("train"):
        m = load_motion(clip)
        for k in range(times):
            save_motion(copy_path(out, clip, k), m)
    return out


def test_trainset_holds_the_basic_clips_and_the_first_k_copies(tmp_path, basic):
    copies = _write_copies(basic, tmp_path / "copies", 3)
    arm = ArmConfig("PoseAugment", "poseaug", times=(1, 2))
    ts = build_trainset(Variant(arm, 2), basic, copies, tmp_path / "ts2")
    index = load_dataset(ts.root)
    n_train = len(basic.files("train"))
    assert len(index.files("train")) == 3 * n_train and ts.copies == 2 * n_train
    assert [p.resolve() for p in index.files("val")] == [p.resolve() for p in basic.files("val")]  # never augmented
    assert index.files("test") == []  # the test set never enters a training set
    names = sorted(p.name for p in index.files("train"))
    assert all(not n.endswith("_aug2.npz") for n in names)
    assert ts.train_frames == 3 * sum(e.frames for e in basic.ok if e.split == "train")
    for p in index.files("train"):
        assert load_motion(p).num_frames > 0  # relative paths resolve
    base = build_trainset(Variant(ArmConfig("NoAug", "noaug"), 0), basic, None, tmp_path / "ts0")
    assert base.copies == 0 and base.train_clips == n_train


def test_trainset_with_missing_copies_fails(tmp_path, basic):
    copies = _write_copies(basic, tmp_path / "copies", 1)
    arm = ArmConfig("PoseAugment", "poseaug", times=(2,))
    with pytest.raises(StudyError, match="missing augmented copy"):
        build_trainset(Variant(arm, 2), basic, copies, tmp_path / "ts")
    with pytest.raises(StudyError, match="no augmented copies"):
        build_trainset(Variant(arm, 2), basic, None, tmp_path / "ts")


def test_bandai_selection_by_content_and_style(tmp_path):
    assert parse_bandai_name("dataset-1_walk-back_not-confident_001") == ("walk-back", "not-confident", "001")
    assert parse_bandai_name("LICENSE") is None
    root = tmp_path / "bandai"
    root.mkdir()
    for content in ("walk", "run", "bow"):
        for style in ("normal", "happy", "sad", "old"):
            (root / f"dataset-1_{content}_{style}_001.bvh").write_text("")
    s = DataSettings(kind="bandai", bandai_dir=str(root), contents=("walk", "run"), train_styles=("normal", "happy"),
                     val_styles=("sad",))
    chosen = select_bandai_clips(s)
    assert sorted(p.name for p in chosen["train"]) == sorted(
        f"dataset-1_{c}_{st}_001.bvh" for c in ("walk", "run") for st in ("normal", "happy"))
    assert [p.name for p in chosen["val"]] == ["dataset-1_run_sad_001.bvh", "dataset-1_walk_sad_001.bvh"]
    assert sorted(p.name for p in chosen["test"]) == ["dataset-1_run_old_001.bvh", "dataset-1_walk_old_001.bvh"]
    with pytest.raises(InputError, match="dance"):
        select_bandai_clips(DataSettings(kind="bandai", bandai_dir=str(root), contents=("dance",),
                                         train_styles=("normal",)))
    with pytest.raises(InputError, match="test split empty"):
        select_bandai_clips(DataSettings(kind="bandai", bandai_dir=str(root), contents=("walk",),
                                         train_styles=("normal", "happy"), val_styles=("sad", "old")))
