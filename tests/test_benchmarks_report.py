"""BENCHMARKS.md's collation: every shipped result file is read by its formatter (none is an
"unreadable result" row), and a study over several basic sets and a controls file give their rows."""

from __future__ import annotations

import importlib.util
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _report():
    spec = importlib.util.spec_from_file_location("bench_report", REPO / "benchmarks" / "report.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _ms(mean: float, std: float = 0.5, n: int = 3) -> dict:
    return {"mean": mean, "std": std, "n": n}


def test_every_shipped_result_file_has_rows():
    text = _report().build()
    assert "unreadable result" not in text
    assert text.count("\n## ") >= 10  # one section per result file


def test_a_suite_gives_each_set_s_rows_the_reference_and_the_costs():
    variants = [{"key": "noaug", "label": "NoAug"}, {"key": "pa-4x", "label": "PoseAugment 4x"},
                {"key": "quiet", "label": "NoAug (quiet)"},
                {"key": "pa-quiet", "label": "PoseAugment (quiet) 4x", "compare_to": "quiet"}]
    summary = {"noaug": {"n": 3, "abs": {"pos_cm": _ms(7.08), "ang_deg": _ms(15.79)}, "rel": {}},
               "pa-4x": {"n": 3, "abs": {}, "rel": {"pos_cm": _ms(-1.1, 1.3), "ang_deg": _ms(2.3, 1.0)}},
               "pa-quiet": {"n": 2, "abs": {}, "rel": {"pos_cm": _ms(-1.4, 1.4, 2)}}}
    suite = {"format": "poseaug_stream.experiment_suite_results",
             "sets": [{"name": "loco", "status": "ran", "summary": summary, "variants": variants, "baseline": "noaug"},
                      {"name": "small", "status": "not started"}],
             "reference": {"name": "dataset-2", "summary": {"noaug": {"abs": {"pos_cm": _ms(5.5), "ang_deg": _ms(12.25)}}}},
             "costs": {"total_cpu_s": 7200.0, "total_wall_s": 18000.0}}
    rows = _report().FORMAT_ROWS[suite["format"]](suite)
    assert rows[0] == ("loco: NoAug (baseline)", "pos 7.08 cm, ang 15.79 deg", "absolute; 3 seeds")
    assert rows[1] == ("loco: PoseAugment 4x", "pos -1.1 ± 1.3 %, ang +2.3 ± 1.0 %", "vs NoAug, same seed; 3 seeds")
    assert rows[2] == ("loco: PoseAugment (quiet) 4x", "pos -1.4 ± 1.4 %, ang –", "vs NoAug (quiet), same seed; 2 seeds")
    assert rows[3] == ("small", "not run yet", "")
    assert rows[4][1] == "pos 5.50 cm, ang 12.25 deg" and "dataset-2" in rows[4][0]
    assert rows[5] == ("costs", "2.00 CPU h", "5.00 h of units' wall (overlapping)")


def test_controls_give_their_change_against_noaug_and_the_anchor():
    controls = {"format": "poseaug_stream.study_controls", "controls": [
        {"name": "anchor", "status": "ran", "changed": "none", "vs_anchor": {},
         "vs_baseline": {"pos_cm": _ms(-1.1, 1.3), "ang_deg": _ms(2.3, 1.0)}},
        {"name": "scale 1", "status": "ran", "changed": "latent scale 1.0",
         "vs_baseline": {"pos_cm": _ms(-3.0, 1.0), "ang_deg": _ms(-2.0, 1.0)},
         "vs_anchor": {"pos_cm": _ms(-1.9, 0.4), "ang_deg": _ms(-4.3, 0.2)}},
        {"name": "later", "status": "not run", "changed": "5x updates"}]}
    rows = _report().FORMAT_ROWS[controls["format"]](controls)
    assert rows[0] == ("anchor", "pos -1.1 ± 1.3 %, ang +2.3 ± 1.0 %", "vs its NoAug, same seed; the anchor; none")
    assert rows[1][1] == "pos -3.0 ± 1.0 %, ang -2.0 ± 1.0 %"
    assert "vs anchor pos -1.9 ± 0.4 pt, ang -4.3 ± 0.2 pt" in rows[1][2]
    assert rows[2] == ("later", "not run yet", "5x updates")
