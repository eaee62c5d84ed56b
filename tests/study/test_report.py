"""The table writer: NoAug absolute, the other arms relative to it per seed, mean +- std; plots; rates."""

from __future__ import annotations

import json

import pytest

from poseaug_stream.study.report import (
    estimate_study, format_table, measured_rates, plot_factors, summarize,
)

METRICS = ("pos_cm", "ang_deg")
VARIANTS = [
    {"key": "noaug", "label": "NoAug", "arm": "NoAug", "kind": "noaug", "factor": 0, "sigma": 0.0,
     "train_minutes": 2.0},
    {"key": "jitter", "label": "Jitter", "arm": "Jitter", "kind": "jitter", "factor": 0, "sigma": 0.05,
     "train_minutes": 2.0},
    {"key": "pa-1x", "label": "PoseAugment 1x", "arm": "PoseAugment", "kind": "poseaug", "factor": 1, "sigma": 0.0,
     "train_minutes": 4.0},
    {"key": "pa-2x", "label": "PoseAugment 2x", "arm": "PoseAugment", "kind": "poseaug", "factor": 2, "sigma": 0.0,
     "train_minutes": 6.0},
]


def _run(variant, seed, pos, ang, status="done"):
    return {"variant": variant, "seed": seed, "status": status, "test": {"pos_cm": pos, "ang_deg": ang}, "dip": None}


RUNS = [
    _run("noaug", 0, 10.0, 20.0), _run("noaug", 1, 12.0, 22.0),
    _run("jitter", 0, 10.0, 21.0), _run("jitter", 1, 12.0, 22.0),
    _run("pa-1x", 0, 9.0, 19.0), _run("pa-1x", 1, 10.8, 19.8),
    _run("pa-2x", 0, 8.0, 18.0), _run("pa-2x", 1, 99.0, 99.0, status="failed"),
]


def _results(runs=RUNS):
    summary = {"test": summarize(runs, [v["key"] for v in VARIANTS], "noaug", "test", METRICS), "dip": {}}
    return {"config": {"study": {"metrics": list(METRICS), "name": "tiny"}}, "summary": summary,
            "baseline": "noaug", "variants": VARIANTS}


def test_summary_pairs_seeds_and_skips_failed_runs():
    s = _results()["summary"]["test"]
    assert s["noaug"]["abs"]["pos_cm"] == pytest.approx({"mean": 11.0, "std": 2 ** 0.5, "n": 2})
    assert s["noaug"]["rel"] == {}
    # paired: -10 % for both seeds even though the absolute errors differ by seed
    assert s["pa-1x"]["rel"]["pos_cm"]["mean"] == pytest.approx(-10.0)
    assert s["pa-1x"]["rel"]["pos_cm"]["std"] == pytest.approx(0.0, abs=1e-9)
    assert s["jitter"]["rel"]["ang_deg"]["mean"] == pytest.approx(2.5)
    assert s["pa-2x"]["n"] == 1 and s["pa-2x"]["rel"]["pos_cm"]["mean"] == pytest.approx(-20.0)


def test_table_rows_and_formats():
    text = format_table(_results())
    lines = text.splitlines()
    assert lines[0] == "| Arm | Training data | Pos err (cm) | Ang err (deg) |"
    assert lines[2] == "| NoAug | 1x (2.0 min) | 11.00 ± 1.41 | 21.00 ± 1.41 |"
    assert lines[3].startswith("| Jitter (σ = 0.05) | 1x (2.0 min) | +0.0 ± 0.0 % | +2.5 ± 3.5 % |")
    assert lines[4] == "| PoseAugment 1x | 2x (4.0 min) | -10.0 ± 0.0 % | -7.5 ± 3.5 % |"  # -5 % and -10 %
    assert lines[5] == "| PoseAugment 2x | 3x (6.0 min) | -20.0 % | -10.0 % |"  # one seed: no spread
    assert "Mean ± sample std over 2 seeds" in text and "relative to it with the same seed" in text


def test_table_leaves_out_variants_without_runs():
    text = format_table(_results([r for r in RUNS if r["variant"] != "jitter"]))
    assert "Jitter" not in text and "PoseAugment 1x" in text


def test_plot_writes_a_png(tmp_path):
    path = tmp_path / "p.png"
    plot_factors(_results(), "test", path)
    assert path.read_bytes()[:4] == b"\x89PNG"


def test_rates_and_estimate():
    units = {
        "run/noaug/s0": {"status": "done", "spent": {"wall_s": 12.0, "cpu_s": 10.0, "child_cpu_s": 0.0},
                         "result": {"train_cpu_s": 8.0, "train_wall_s": 10.0, "epochs": 2, "trained_epochs": 2,
                                    "trainset": {"train_frames": 400}, "eval_s": 1.0}},
        "vae/poseaugment": {"status": "done", "spent": {"wall_s": 6.0, "cpu_s": 5.0, "child_cpu_s": 0.0},
                            "result": {"train_frames": 500, "epochs": 2}},
        "physics/poseaugment": {"status": "done", "spent": {"wall_s": 2.0, "cpu_s": 0.5, "child_cpu_s": 1.5},
                                "result": {"frames": 1000}},
        "run/x/s0": {"status": "running", "spent": {"wall_s": 99.0}},
    }
    rates = measured_rates(units)
    assert rates["transpose_cpu_s_per_frame_epoch"] == pytest.approx(8.0 / 800)
    assert rates["vae_cpu_s_per_frame_epoch"] == pytest.approx(5.0 / 1000)
    assert rates["physics_cpu_s_per_frame"] == pytest.approx(2.0 / 1000)
    est = estimate_study([{"unit": "run", "key": "r", "work": 1600}, {"unit": "physics", "key": "p", "work": 10},
                          {"unit": "augment", "key": "a", "work": 10}], rates)
    assert est["units"][0]["seconds"] == pytest.approx(16.0 + 1.0)
    assert est["missing"] == ["augment"] and est["total_s"] == pytest.approx(17.0 + 0.02)
    plan = [{"unit": "run", "key": "r1", "work": 1600}, {"unit": "run", "key": "r2", "work": 1600},
            {"unit": "physics", "key": "p", "work": 1000}]
    one, two = estimate_study(plan, rates, "wall", jobs=1), estimate_study(plan, rates, "wall", jobs=2)
    stage = rates["physics_wall_s_per_frame"] * 1000
    assert two["total_s"] - stage == pytest.approx((one["total_s"] - stage) / 2)  # runs share, stages do not
    assert one["units"] == two["units"]


STUDY_TOML = """
[study]
name = "partial"
seeds = [0, 1]
metrics = ["pos_cm", "ang_deg"]
[data]
kind = "dataset"
path = "data"
[[arms]]
name = "NoAug"
kind = "noaug"
[[arms]]
name = "Jitter"
kind = "jitter"
sigma = 0.05
[[arms]]
name = "Jitter 2"
kind = "jitter"
sigma = 0.1
"""


def _partial_study(tmp_path):
    """A study folder whose run recorded its command and finished 3 of 6 runs."""
    from poseaug_stream.study.config import load_config
    from poseaug_stream.study.scheduler import StudyRunner

    (tmp_path / "study.toml").write_text(STUDY_TOML)
    out = tmp_path / "results"
    runner = StudyRunner(load_config(tmp_path / "study.toml"), out, command="poseaug experiment run study.toml -o results")
    metrics = {"pos_cm": 10.0, "ang_deg": 20.0}
    for key in ("run/noaug/s0", "run/noaug/s1", "run/jitter/s0"):
        runner.state.update(key, status="done", result={"test": metrics}, fingerprint="f")
    runner.state.update("run/jitter/s1", status="interrupted", fingerprint="f")
    runner.state.update("run/jitter-2/s0", status="failed", error="ValueError: boom", fingerprint="f")
    return tmp_path / "study.toml", out


def test_report_of_a_partial_study_names_what_is_missing_and_the_command(tmp_path, capsys):
    from poseaug_stream.cli import main
    from poseaug_stream.study.report import RESULTS_FILE, TABLE_FILE

    config, out = _partial_study(tmp_path)
    # `experiment report` is not the study's command: the report keeps the one the run recorded
    assert main(["experiment", "report", str(config), "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    md = (out / TABLE_FILE).read_text()
    assert "- Command: `poseaug experiment run study.toml -o results`" in md and "library call" not in md
    assert "## Not finished: 3 of 6 runs" in md
    assert "- Jitter (σ = 0.05): seed 1 (interrupted)\n" in md
    assert "- Jitter 2 (σ = 0.1): seed 0 (failed: ValueError: boom), seed 1 (not started); not in the table" in md
    assert "NoAug" not in md.split("## Not finished")[1].split("\n\n")[2]
    assert "Finish them with `poseaug experiment run study.toml -o results`" in md
    results = json.loads((out / RESULTS_FILE).read_text())
    assert [(m["variant"], m["seed"], m["status"]) for m in results["missing"]] == [
        ("jitter", 1, "interrupted"), ("jitter-2", 0, "failed"), ("jitter-2", 1, "not started")]
    assert "3 of 6 runs not finished (Jitter seed 1, Jitter 2 seeds 0, 1)" in printed
    assert "poseaug experiment run study.toml -o results" in printed


def test_report_without_a_recorded_command_says_how_to_run_it(tmp_path):
    from poseaug_stream.study.config import load_config
    from poseaug_stream.study.record import StudyRecord
    from poseaug_stream.study.report import TABLE_FILE, write_report

    (tmp_path / "study.toml").write_text(STUDY_TOML)
    write_report(StudyRecord.read(load_config(tmp_path / "study.toml"), tmp_path / "r"))  # nothing ran there yet
    md = (tmp_path / "r" / TABLE_FILE).read_text()
    assert "- Command: not recorded (run from Python)" in md
    assert f"Finish them with `poseaug experiment run {tmp_path / 'study.toml'} -o {tmp_path / 'r'}`" in md
