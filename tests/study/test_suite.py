"""A tiny suite end to end through the real stages: two basic sets, a prior made by training a
1-epoch VAE here, the no-sensor-noise pair with compare_to, and the reference on a tiny corpus of
BVH files written here (dataset-2 names, reserved takes included to check they stay out).

Run 1 has no corpus folder (the reference is skipped and the reports say how to add it); run 2
adds it (only the reference trains); run 3 trains nothing. Then the prior file changes: its
copies' fingerprint changes, the self-trained VAE's copies' does not."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

import poseaug_stream.augment.files as augment_files
import poseaug_stream.augment.train_vae as train_vae_module
import poseaug_stream.mocap.train as mocap_train
from poseaug_stream.augment.representation import motion_to_frames
from poseaug_stream.augment.train_vae import TrainConfig as VAETrainConfig
from poseaug_stream.augment.train_vae import train_vae
from poseaug_stream.augment.vae import load_vae, save_vae
from poseaug_stream.data.bvh import write_bvh
from poseaug_stream.data.dataset import load_dataset
from poseaug_stream.data.procedural_dataset import write_motion_dataset
from poseaug_stream.study.arms import Source
from poseaug_stream.study.report import paired_change
from poseaug_stream.study.scheduler import StudyRunner
from poseaug_stream.study.state import StudyState
from poseaug_stream.study.suite import parse_suite
from poseaug_stream.study.suite_runner import SuiteRunner, plan_suite
from tests.mocap.helpers import TINY_HIDDEN, swing_motion

REPO = Path(__file__).resolve().parents[2]
DS2_CORPUS = REPO / "examples" / "corpus_bandai_ds2.toml"
RESERVED = (1, 2, 3)  # take ids the corpus rule keeps out (001-005)


class _Count:
    """Counts the calls of a wrapped function."""

    def __init__(self, real):
        self.calls, self.real = 0, real

    def __call__(self, *args, **kwargs):
        self.calls += 1
        return self.real(*args, **kwargs)


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    root = tmp_path_factory.mktemp("suite_inputs")
    for name, first in (("basic_a", 0), ("basic_b", 10)):  # two basic sets of different motion
        write_motion_dataset(root / name, [swing_motion(1.0, seed=first + s) for s in range(6)], seed=0,
                             split=(0.5, 0.25, 0.25))
    # the prior: a VAE trained (1 epoch) on other motion than either basic set
    frames = [motion_to_frames(swing_motion(2.0, seed=20 + s)).float() for s in range(4)]
    train_vae(frames[:3], frames[3:], 60.0, root / "prior_run", VAETrainConfig(epochs=1, batch_size=8, warmup_steps=0),
              progress=False)
    # the reference corpus: dataset-2 names; 18 takes it may use (006-023) and reserved ones it must not
    ds2 = root / "ds2"
    ds2.mkdir()
    for take in RESERVED + tuple(range(6, 24)):
        motion = swing_motion(1.0, seed=40 + take)
        motion.rotations[:, [4, 5]] = np.eye(3)  # straight knees: random swings can bend them backwards,
        write_bvh(ds2 / f"dataset-2_walk_normal_{take:03d}.bvh", motion)  # which the BVH import rejects
    return {"a": root / "basic_a", "b": root / "basic_b", "prior": root / "prior_run" / "vae.pt", "ds2": ds2}


def _suite(tmp_path, inputs):
    raw = {
        "study": {"name": "tiny suite", "seeds": [0], "threads": 1, "physics_executor": "serial",
                  "physics_workers": 1, "metrics": ["pos_cm", "ang_deg"]},
        "data": {"kind": "dataset", "path": str(inputs["a"])},
        "vae": {"epochs": 1, "batch_size": 8, "warmup_steps": 0},
        "generation": {"window": 60},
        "prior": {"file": str(inputs["prior"]), "latent_scale": 2.0},
        "transpose": {"epochs": 2, "batch_size": 4, "window": 60, "hidden": list(TINY_HIDDEN), "budget": "epochs",
                      "imu_noise": "realistic"},
        "arms": [{"name": "NoAug", "kind": "noaug"},
                 {"name": "PA", "kind": "poseaug", "times": [1], "vae": "prior"},
                 {"name": "PA self", "kind": "poseaug", "times": [1], "physics": False},
                 {"name": "NoAug nn", "kind": "noaug", "imu_noise": "none"},
                 {"name": "PA nn", "kind": "poseaug", "times": [1], "vae": "prior", "physics": False,
                  "imu_noise": "none", "compare_to": "NoAug nn"}],
        "basic_sets": [{"name": "A"}, {"name": "B", "data": {"path": str(inputs["b"])}, "arms": ["NoAug", "PA"]}],
        "reference": {"corpus": str(DS2_CORPUS), "name": "tiny ds2", "epochs": 1, "seeds": [0]},
    }
    return parse_suite(raw, tmp_path / "study.toml")


def _json(path: Path) -> dict:
    return json.loads(path.read_text(encoding="utf-8"))


def test_suite_runs_resumes_and_fingerprints_the_prior(tmp_path, inputs, monkeypatch):
    suite = _suite(tmp_path, inputs)
    out = tmp_path / "out"
    cmd = "poseaug experiment run study.toml -o out"

    # 1. no corpus folder: both basic sets run, the reference is skipped and the reports say how to add it
    combined = SuiteRunner(suite, out, progress=False, command=cmd).run_all()
    for slug in ("a", "b"):
        for name in ("state.json", "results.json", "results.md", "error_vs_factor_test.png"):
            assert (out / slug / name).is_file(), (slug, name)
    assert not (out / "reference").exists() and combined["reference"]["status"] == "skipped"
    assert "Not trained (no --corpus-source was given). Add it with `--corpus-source" in (out / "results.md").read_text()
    assert "The reference row (NoAug trained on the tiny ds2 corpus, 1 epochs) is not here" in \
        (out / "a" / "results.md").read_text()
    assert "_reference" not in combined["sets"][0]["summary"]

    # 2. the same command with the corpus folder: only the reference trains (1 epoch), then scores on both sets
    epochs = _Count(mocap_train.train_epoch)
    monkeypatch.setattr(mocap_train, "train_epoch", epochs)
    combined = SuiteRunner(suite, out, corpus_source=inputs["ds2"], progress=False, command=cmd).run_all()
    assert epochs.calls == 1
    assert combined["reference"]["status"] == "done"
    corpus = load_dataset(out / "reference" / "cache" / "corpus")
    takes = sorted(int(Path(e.source).stem.rsplit("_", 1)[1]) for e in corpus.ok)
    assert takes == list(range(6, 24)) and not set(RESERVED) & set(takes)  # the reserved takes never enter
    assert combined["reference"]["corpus"]["excluded"] == {"exclude 'dataset-2_*_00[1-5].bvh'": len(RESERVED)}

    per_set = {slug: _json(out / slug / "results.json") for slug in ("a", "b")}
    assert [s["slug"] for s in combined["sets"]] == ["a", "b"]
    for s in combined["sets"]:  # the combined numbers are the basic sets' own
        assert s["summary"] == per_set[s["slug"]]["summary"]["test"]
        assert s["variants"] == per_set[s["slug"]]["variants"]
    a, b = per_set["a"], per_set["b"]
    assert [v["key"] for v in a["variants"]] == ["noaug", "pa-1x", "pa-self-1x", "noaug-nn", "pa-nn-1x", "_reference"]
    assert [v["key"] for v in b["variants"]] == ["noaug", "pa-1x", "_reference"]
    # relative changes are against compare_to, the same seed: PA nn against NoAug nn, the reference against each set's NoAug
    for results, key, ref in ((a, "pa-nn-1x", "noaug-nn"), (a, "pa-1x", "noaug"), (a, "_reference", "noaug"),
                              (b, "_reference", "noaug")):
        for m in ("pos_cm", "ang_deg"):
            expected = paired_change(results["runs"], key, ref, "test", m)
            assert len(expected) == 1 and results["summary"]["test"][key]["rel"][m]["mean"] == pytest.approx(expected[0])
    nn_vs_noaug = paired_change(a["runs"], "pa-nn-1x", "noaug", "test", "pos_cm")[0]
    assert a["summary"]["test"]["pa-nn-1x"]["rel"]["pos_cm"]["mean"] != pytest.approx(nn_vs_noaug)
    ref_a = next(r for r in a["runs"] if r["variant"] == "_reference")["test"]
    ref_b = next(r for r in b["runs"] if r["variant"] == "_reference")["test"]
    assert ref_a != ref_b  # one model, each basic set's own test set
    table = (out / "a" / "results.md").read_text()
    assert "| Reference: NoAug on the tiny ds2 corpus (0.3 min) | corpus (0.3 min) |" in table
    assert "| PA nn 1x (vs NoAug nn) | 2x" in table
    # each condition's copies get their own rows
    assert {s["key"] for s in a["sources"]} == {"augment/poseaugment", "augment/prior-poseaugment",
                                               "physics/prior-poseaugment"}
    assert a["prior"]["latent_scale"] == 2.0 and a["prior"]["latent_scale_from"] == "config"
    md = (out / "results.md").read_text()
    assert "## A" in md and "## B" in md and "## Conclusion data" in md and "| PA 1x | prior | NoAug |" in md
    rows = {r["variant"]: r for r in combined["sets"][0]["conclusion"]["rows"]}
    assert rows["pa-nn-1x"]["compare_to"] == "noaug-nn" and rows["pa-1x"]["vs_compare_to"]["pos_cm"]["mean"] == \
        pytest.approx(a["summary"]["test"]["pa-1x"]["rel"]["pos_cm"]["mean"])

    # 3. again: nothing is trained, generated or evaluated; every unit of every study is done
    vae_calls, gen_calls = _Count(train_vae_module.train_vae), _Count(augment_files.augment_clips)
    monkeypatch.setattr(train_vae_module, "train_vae", vae_calls)
    monkeypatch.setattr(augment_files, "augment_clips", gen_calls)
    again = SuiteRunner(suite, out, corpus_source=inputs["ds2"], progress=False, command=cmd).run_all()
    assert (epochs.calls, vae_calls.calls, gen_calls.calls) == (1, 0, 0)
    for folder in ("a", "b", "reference"):
        units = StudyState(out / folder / "state.json").units
        assert units and {u["status"] for u in units.values()} == {"done"}, folder
    assert again["sets"][0]["summary"] == combined["sets"][0]["summary"]

    # the plan lists every set's units and the reference's
    plan = plan_suite(suite, out, inputs["ds2"])
    assert [r["key"] for r in plan["sets"][1]["rows"]] == ["augment/prior-poseaugment", "physics/prior-poseaugment",
                                                           "run/noaug/s0", "run/pa-1x/s0"]
    assert [r["key"] for r in plan["reference"]["rows"]] == ["reference/run/noaug/s0", "a/reference/s0", "b/reference/s0"]

    # 4. another prior file: the prior's copies get a new fingerprint (and are made again), the self VAE's do not
    state_a = StudyState(out / "a" / "state.json")
    old_prior, old_self = (state_a.get(k)["fingerprint"] for k in ("augment/prior-poseaugment", "augment/poseaugment"))
    loaded = load_vae(inputs["prior"])
    with torch.no_grad():
        next(loaded.model.parameters()).add_(0.01)
    save_vae(inputs["prior"], loaded.model, loaded.fps, loaded.info)
    runner = StudyRunner(suite.sets[0].config, out / "a", progress=False)
    _, new_prior = runner.source(Source("poseaugment", False, "prior"), None)
    _, new_self = runner.source(Source("poseaugment", False, "self"), None)
    assert new_prior != old_prior and new_self == old_self
    assert gen_calls.calls == 1 and vae_calls.calls == 0
    assert runner.state.get("augment/prior-poseaugment")["fingerprint"] == new_prior
