"""The table writer: NoAug absolute, the other arms relative to it per seed, mean +- std; plots; rates."""

from __future__ import annotations

import pytest

from poseaug_stream.mocap.experiment.report import (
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
