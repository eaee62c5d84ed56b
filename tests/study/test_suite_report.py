"""The tables with several noaug arms and a reference row, and the suite's conclusion data:
paired changes against each arm's compare_to and against Jitter, the seed-spread test, the target."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from poseaug_stream.study.report import format_table, summarize
from poseaug_stream.study.suite_report import conclusion_rows, format_conclusion

METRICS = ("pos_cm", "ang_deg")
REPO_EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def _v(key, label, kind, factor=0, compare_to="noaug", imu_noise="realistic", vae=None, minutes=2.0):
    return {"key": key, "label": label, "arm": label, "kind": kind, "factor": factor, "sigma": 0.05 * (kind == "jitter"),
            "compare_to": compare_to, "imu_noise": imu_noise, "vae": vae, "physics": True if vae else None,
            "train_minutes": minutes}


VARIANTS = [
    _v("noaug", "NoAug", "noaug", compare_to=None),
    _v("jitter", "Jitter", "jitter"),
    _v("pa-4x", "PoseAugment 4x", "poseaug", 4, vae="prior", minutes=10.0),
    _v("nn", "NoAug nn", "noaug", imu_noise="none"),
    _v("pa-nn-4x", "PA nn 4x", "poseaug", 4, compare_to="nn", imu_noise="none", vae="prior", minutes=10.0),
    _v("_reference", "Reference: NoAug on the dataset-2 corpus (164 min)", "reference", minutes=164.4),
]
# per seed: (pos, ang)
VALUES = {
    "noaug": [(10.0, 20.0), (11.0, 22.0), (12.0, 21.0)],
    "jitter": [(10.0, 20.0), (11.0, 22.0), (12.0, 21.0)],
    "pa-4x": [(9.0, 18.0), (9.9, 19.8), (10.8, 18.9)],       # -10 % pos and ang every seed
    "nn": [(20.0, 40.0), (22.0, 44.0), (24.0, 42.0)],         # +100 % vs NoAug
    "pa-nn-4x": [(19.0, 40.0), (23.1, 44.0), (25.44, 42.0)],  # -5, +5, +6 % pos vs nn: within the spread
    "_reference": [(5.0, 10.0)],                              # seed 0 only
}
RUNS = [{"variant": k, "seed": s, "status": "done", "test": {"pos_cm": p, "ang_deg": a}}
        for k, rows in VALUES.items() for s, (p, a) in enumerate(rows)]


def _results():
    compare = {v["key"]: v["compare_to"] for v in VARIANTS}
    return {"config": {"study": {"metrics": list(METRICS)}}, "baseline": "noaug", "variants": VARIANTS,
            "runs": RUNS, "summary": {"test": summarize(RUNS, [v["key"] for v in VARIANTS], compare, "test", METRICS)}}


def test_relative_changes_follow_compare_to():
    s = _results()["summary"]["test"]
    assert s["noaug"]["rel"] == {} and s["noaug"]["abs"]["pos_cm"]["mean"] == pytest.approx(11.0)
    assert s["pa-4x"]["rel"]["pos_cm"]["mean"] == pytest.approx(-10.0)
    assert s["nn"]["rel"]["pos_cm"]["mean"] == pytest.approx(100.0)
    # against NoAug nn, not NoAug: -5, +5, +6 %
    assert s["pa-nn-4x"]["rel"]["pos_cm"]["mean"] == pytest.approx(2.0)
    assert s["pa-nn-4x"]["rel"]["pos_cm"]["std"] == pytest.approx(37.0 ** 0.5)
    assert s["_reference"]["n"] == 1 and s["_reference"]["rel"]["ang_deg"]["mean"] == pytest.approx(-50.0)


def test_table_marks_other_comparisons_and_shows_the_reference_row():
    lines = format_table(_results()).splitlines()
    assert lines[2] == "| NoAug | 1x (2.0 min) | 11.00 ± 1.00 | 21.00 ± 1.00 |"
    assert lines[6] == "| PA nn 4x (vs NoAug nn) | 5x (10.0 min) | +2.0 ± 6.1 % | +0.0 ± 0.0 % |"
    assert lines[7] == "| Reference: NoAug on the dataset-2 corpus (164 min) | corpus (164 min) | -50.0 % | -50.0 % |"
    assert "or to the arm named after \"vs\"" in lines[9]
    assert lines[10] == "Absolute errors of NoAug nn: Pos err (cm) 22.00 ± 2.00, Ang err (deg) 42.00 ± 2.00."


def test_conclusion_data_against_noaug_and_jitter():
    c = conclusion_rows(_results())
    rows = {r["variant"]: r for r in c["rows"]}
    assert list(rows) == ["pa-4x", "pa-nn-4x"]  # the PoseAugment variants only
    pa = rows["pa-4x"]
    assert pa["compare_to"] == "noaug" and pa["jitter"] == "jitter" and pa["vae"] == "prior"
    for m in METRICS:
        assert pa["vs_compare_to"][m]["mean"] == pytest.approx(-10.0)
        assert pa["vs_compare_to"][m]["exceeds_spread"] is True  # the same -10 % every seed
        assert pa["vs_jitter"][m]["mean"] == pytest.approx(-10.0)
    assert pa["meets_target"] is True
    nn = rows["pa-nn-4x"]
    assert nn["compare_label"] == "NoAug nn" and nn["jitter"] is None  # Jitter trained with other IMU noise
    assert nn["vs_compare_to"]["pos_cm"]["exceeds_spread"] is False and nn["meets_target"] is False
    assert c["baseline_spread_percent"]["pos_cm"] == pytest.approx(100.0 * 1.0 / 11.0)
    text = format_conclusion({"sets": [{"name": "set A", "status": "ran", "conclusion": c}]})
    assert "| PoseAugment 4x | prior | NoAug | **-10.0 ± 0.0 %** | **-10.0 ± 0.0 %** | **-10.0 ± 0.0 %** |" in text
    assert "| PA nn 4x | prior | NoAug nn | +2.0 ± 6.1 % | +0.0 ± 0.0 % | – | – | no |" in text
    assert "NoAug's seed-to-seed spread (std / mean): Pos err (cm) 9.1 %, Ang err (deg) 4.8 %." in text


SUITE_TOML = f"""
[study]
name = "partial suite"
seeds = [0]
metrics = ["pos_cm", "ang_deg"]
[data]
kind = "dataset"
path = "data_a"
[[arms]]
name = "NoAug"
kind = "noaug"
[[arms]]
name = "Jitter"
kind = "jitter"
sigma = 0.05
[[basic_sets]]
name = "A"
[[basic_sets]]
name = "B"
data = {{ path = "data_b" }}
[reference]
corpus = "{REPO_EXAMPLES}/corpus_bandai_ds2.toml"
epochs = 1
"""


def test_report_of_a_suite_whose_second_set_has_not_started(tmp_path, capsys):
    """``experiment report`` on an interrupted suite: the finished set's table, the set not started
    and the missing reference named with what to run."""
    from poseaug_stream.cli import main
    from poseaug_stream.study.scheduler import StudyRunner
    from poseaug_stream.study.suite import load_suite

    config = tmp_path / "suite.toml"
    config.write_text(SUITE_TOML)
    out = tmp_path / "out"
    suite = load_suite(config)
    runner = StudyRunner(suite.sets[0].config, out / "a", command="poseaug experiment run suite.toml -o out")
    for key, pos in (("run/noaug/s0", 10.0), ("run/jitter/s0", 9.0)):
        runner.state.update(key, status="done", result={"test": {"pos_cm": pos, "ang_deg": 20.0}}, fingerprint="f")
    assert main(["experiment", "report", str(config), "-o", str(out)]) == 0
    assert "reference skipped" in capsys.readouterr().out
    md = (out / "results.md").read_text()
    assert "| Jitter (σ = 0.05) | 1x | -10.0 % | +0.0 % |" in md
    assert "## B\n\nNot started yet: `poseaug experiment run suite.toml -o out` runs it" in md
    assert "Not trained (no --corpus-source was given)" in md
    combined = json.loads((out / "results.json").read_text())
    assert [s["status"] for s in combined["sets"]] == ["ran", "not started"]
    assert combined["sets"][0]["summary"]["jitter"]["rel"]["pos_cm"]["mean"] == pytest.approx(-10.0)
    assert main(["experiment", "report", str(config), "-o", str(tmp_path / "empty")]) == 2  # nothing ran there
