"""A tiny whole study through the real stages: interrupted in the middle of an arm, resumed, re-planned."""

from __future__ import annotations

import json

import pytest

import poseaug_stream.mocap.train as mocap_train
from poseaug_stream.study.config import parse_config
from poseaug_stream.study.scheduler import plan_study, run_study
from poseaug_stream.study.state import StudyState
from tests.mocap.helpers import TINY_HIDDEN, write_swing_dataset
from tests.mocks.fake_datasets import write_dip_tree


def _config(tmp_path, data_dir, sigma=0.05):
    raw = {
        "study": {"name": "tiny", "seeds": [0], "threads": 1, "physics_executor": "serial", "physics_workers": 1,
                  "metrics": ["pos_cm", "ang_deg"]},
        "data": {"kind": "dataset", "path": str(data_dir)},
        "vae": {"epochs": 1, "batch_size": 8, "warmup_steps": 0},
        "generation": {"window": 60},
        "transpose": {"epochs": 2, "batch_size": 4, "window": 60, "hidden": list(TINY_HIDDEN), "budget": "epochs"},
        "arms": [{"name": "NoAug", "kind": "noaug"}, {"name": "Jitter", "kind": "jitter", "sigma": sigma},
                 {"name": "PoseAugment", "kind": "poseaug", "times": [1]},
                 {"name": "Ours-opt", "kind": "poseaug", "times": [1], "physics": False}],
    }
    return parse_config(raw, tmp_path / "study.toml")


class _Counting:
    """Wraps TransPose's train_epoch: counts calls, raises KeyboardInterrupt on call ``stop_at``."""

    def __init__(self, stop_at=None):
        self.calls, self.stop_at, self.real = 0, stop_at, mocap_train.train_epoch

    def __call__(self, *args, **kwargs):
        self.calls += 1
        if self.calls == self.stop_at:
            raise KeyboardInterrupt
        return self.real(*args, **kwargs)


@pytest.fixture(scope="module")
def data_dir(tmp_path_factory):
    return write_swing_dataset(tmp_path_factory.mktemp("study") / "basic", n=6, seconds=1.0, split=(0.5, 0.25, 0.25))


def test_interrupted_arm_resumes_and_changed_arms_rerun(tmp_path, data_dir, monkeypatch):
    out = tmp_path / "results"
    cfg = _config(tmp_path, data_dir)
    # 1. interrupted in Jitter's second epoch (train_epoch calls: NoAug 1-2, Jitter 3-4)
    first = _Counting(stop_at=4)
    monkeypatch.setattr(mocap_train, "train_epoch", first)
    with pytest.raises(KeyboardInterrupt):
        run_study(cfg, out, progress=False)
    state = StudyState(out / "state.json")
    assert state.get("run/noaug/s0")["status"] == "done"
    assert state.get("run/jitter/s0")["status"] == "interrupted"
    noaug_log = (out / "runs" / "noaug_s0" / "log.json").read_text()
    assert [r["epoch"] for r in json.loads((out / "runs" / "jitter_s0" / "log.json").read_text())] == [1]

    # 2. the same command again: NoAug is kept, Jitter continues at epoch 2, the rest runs
    again = _Counting()
    monkeypatch.setattr(mocap_train, "train_epoch", again)
    results = run_study(cfg, out, progress=False, command="poseaug experiment run study.toml -o results")
    assert again.calls == 1 + 2 + 2
    assert (out / "runs" / "noaug_s0" / "log.json").read_text() == noaug_log
    assert [r["epoch"] for r in json.loads((out / "runs" / "jitter_s0" / "log.json").read_text())] == [1, 2]
    assert [r["status"] for r in results["runs"]] == ["done"] * 4 and not results["failures"]
    assert set(results["summary"]["test"]) == {"noaug", "jitter", "poseaugment-1x", "ours-opt-1x"}
    for name in ("results.json", "results.md", "error_vs_factor_test.png", ".gitignore"):
        assert (out / name).is_file(), name
    table = (out / "results.md").read_text()
    assert "| NoAug | 1x" in table and "| PoseAugment 1x | 2x" in table and "poseaug experiment run" in table
    # the no-physics ablation trains on the very copies stage 2 started from
    ts_ours = json.loads((out / "cache" / "trainsets" / "ours-opt-1x" / "index.json").read_text())
    ts_pa = json.loads((out / "cache" / "trainsets" / "poseaugment-1x" / "index.json").read_text())
    assert any("/kinematic/" in e["file"] for e in ts_ours["entries"])
    assert any("/physics/" in e["file"] for e in ts_pa["entries"])
    assert {s["key"] for s in results["sources"]} == {"augment/poseaugment", "physics/poseaugment"}
    for src in results["sources"]:  # the copies' IMU against their sources', per sensor
        assert 0 < src["metrics"]["imu_acc_err_rel"] < 10 and len(src["metrics"]["imu"]["acc_err_rms_m_s2"]) == 6
    assert "IMU acc error (% of source RMS)" in table
    assert results["costs"]["rates"]["transpose_cpu_s_per_frame_epoch"] > 0

    # 3. Jitter's sigma changed and DIP given: only Jitter trains again; every run is scored on DIP
    dip = write_dip_tree(tmp_path / "dip", {"s_09": 1, "s_10": 1}, num_frames=90)
    third = _Counting()
    monkeypatch.setattr(mocap_train, "train_epoch", third)
    results = run_study(_config(tmp_path, data_dir, sigma=0.1), out, dip=dip, progress=False)
    assert third.calls == 2
    assert set(results["summary"]["dip"]) == {"noaug", "jitter", "poseaugment-1x", "ours-opt-1x"}
    assert (out / "error_vs_factor_dip.png").is_file() and (out / "runs" / "noaug_s0" / "eval_dip.json").is_file()

    # the plan lists every unit with its work
    rows = plan_study(_config(tmp_path, data_dir), out)
    assert [r["key"] for r in rows if r["unit"] == "run"] == ["run/noaug/s0", "run/jitter/s0",
                                                               "run/poseaugment-1x/s0", "run/ours-opt-1x/s0"]
    assert all(r["work"] > 0 for r in rows)


def test_one_study_per_folder(tmp_path):
    import os

    from poseaug_stream.study.state import StudyLock
    from poseaug_stream.errors import InputError

    with StudyLock(tmp_path):
        with pytest.raises(InputError, match=f"pid {os.getpid()}"):
            with StudyLock(tmp_path):
                pass
    assert not (tmp_path / ".lock").exists()
    (tmp_path / ".lock").write_text("999999999")  # a process that is gone: its lock is taken over
    with StudyLock(tmp_path):
        assert (tmp_path / ".lock").read_text() == str(os.getpid())


def test_parallel_runs_give_the_sequential_results(tmp_path, data_dir, monkeypatch):
    """``jobs = 2`` trains the runs in spawned worker processes; every number is the same as one
    after the other, and the parent records them (state, spent time, report)."""
    from dataclasses import replace

    cfg = _config(tmp_path, data_dir)
    seq = run_study(cfg, tmp_path / "seq", progress=False)
    par_cfg = replace(cfg, study=replace(cfg.study, jobs=2))
    par = run_study(par_cfg, tmp_path / "par", progress=False)
    assert not par["failures"] and [r["status"] for r in par["runs"]] == ["done"] * 4
    for a, b in zip(seq["runs"], par["runs"]):
        assert (a["variant"], a["seed"]) == (b["variant"], b["seed"])
        assert a["test"] == b["test"], a["variant"]
        assert b["spent"]["cpu_s"] > 0
    state = StudyState(tmp_path / "par" / "state.json")
    assert all(state.get(f"run/{k}/s0")["status"] == "done" for k in ("noaug", "jitter", "poseaugment-1x", "ours-opt-1x"))

    # a run whose worker finished but whose parent died before recording it is not trained again
    state.update("run/jitter/s0", status="running")
    calls = _Counting()
    monkeypatch.setattr(mocap_train, "train_epoch", calls)
    again = run_study(cfg, tmp_path / "par", progress=False)
    assert calls.calls == 0
    assert again["runs"][1]["test"] == seq["runs"][1]["test"]
