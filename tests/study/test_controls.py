"""Controlled experiments side by side: paired changes per seed, change against an anchor's change
with the same seed, copies' numbers, rows not run yet, the table and the plot."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

from poseaug_stream.study.controls import Control, changes_by_seed, control_row, format_rows, plot_controls
from poseaug_stream.study.report import summarize
from poseaug_stream.utils.markdown import table_lines, table_problems
from tests.plot_checks import capture_figures

REPO = Path(__file__).resolve().parents[2]


def _study(pos: dict[str, list[float]], compare_to: dict[str, str] | None = None, acc_err: float = 0.78) -> dict:
    """A results.json with one run per (variant, seed): ``pos[variant][seed]`` cm, ang = 2 x pos."""
    compare_to = compare_to or {}
    variants = [{"key": k, "compare_to": compare_to.get(k)} for k in pos]
    runs = [{"variant": k, "seed": s, "status": "done", "test": {"pos_cm": x, "ang_deg": 2 * x, "jitter": 5.0}}
            for k, xs in pos.items() for s, x in enumerate(xs)]
    sources = [{"key": "physics/prior", "label": "prior copies", "copies": 96,
                "metrics": {"e_pos_cm": 4.66, "d_pos_cm": 0.73, "imu_acc_err_rel": acc_err, "imu_ori_err_deg": 14.6}}]
    summary = summarize(runs, list(pos), {k: compare_to.get(k, "noaug") for k in pos}, "test", ("pos_cm", "ang_deg", "jitter"))
    return {"variants": variants, "runs": runs, "baseline": "noaug", "sources": sources, "summary": {"test": summary}}


def test_changes_are_paired_by_seed_and_follow_compare_to():
    res = _study({"noaug": [10.0, 8.0, 5.0], "pa": [9.0, 8.4, 5.0], "quiet": [4.0, 4.0, 4.0], "pa-quiet": [3.0, 5.0, 4.0]},
                 compare_to={"pa-quiet": "quiet"})
    assert changes_by_seed(res, "pa", "pos_cm") == pytest.approx({0: -10.0, 1: 5.0, 2: 0.0})
    assert changes_by_seed(res, "pa-quiet", "pos_cm") == pytest.approx({0: -25.0, 1: 25.0, 2: 0.0})
    res["runs"][4]["status"] = "failed"  # pa, seed 1
    assert changes_by_seed(res, "pa", "pos_cm") == pytest.approx({0: -10.0, 2: 0.0})
    with pytest.raises(KeyError, match="'nope'"):
        changes_by_seed(res, "nope", "pos_cm")


def test_a_control_is_its_change_against_noaug_and_against_the_anchor_with_the_same_seed():
    anchor = _study({"noaug": [10.0, 10.0, 10.0], "pa-4x": [9.0, 10.0, 11.0]})  # -10, 0, +10 %
    other = _study({"noaug": [5.0, 5.0, 5.0], "pa-4x": [4.0, 4.5, 5.0]}, acc_err=0.5)  # -20, -10, 0 %
    c = Control("scale 1", "latent scale 1.0", "ctl", "pa-4x", "physics/prior", ("main", "pa-4x"))
    row = control_row(c, other, anchor)
    assert row["status"] == "ran" and row["seeds"] == [0, 1, 2]
    assert row["vs_baseline"]["pos_cm"]["mean"] == pytest.approx(-10.0)
    assert row["vs_baseline"]["pos_cm"]["std"] == pytest.approx(10.0)
    # per seed: -20 - (-10), -10 - 0, 0 - 10 = -10 pt each: the control helps 10 points more, no spread
    assert row["vs_anchor"]["pos_cm"]["mean"] == pytest.approx(-10.0)
    assert row["vs_anchor"]["pos_cm"]["std"] == pytest.approx(0.0, abs=1e-12)
    assert row["baseline_abs"]["pos_cm"]["mean"] == pytest.approx(5.0)
    assert row["copies"]["imu_acc_err_rel"] == 0.5 and row["copies"]["copies"] == 96
    # the anchor itself gets no "vs anchor"
    own = control_row(Control("anchor", "none", "main", "pa-4x", "physics/prior", ("main", "pa-4x")), anchor, anchor)
    assert own["vs_anchor"] == {} and own["vs_baseline"]["pos_cm"]["mean"] == pytest.approx(0.0)
    # a study not finished, or without the variant, is a row "not run"
    assert control_row(c, None, anchor)["status"] == "not run"
    assert control_row(c, _study({"noaug": [5.0]}), anchor)["status"] == "not run"
    # copies that are not in the study: no copies numbers
    assert control_row(Control("x", "y", "ctl", "pa-4x", "augment/none", ("main", "pa-4x")), other, anchor)["copies"] is None


def test_the_table_has_one_row_per_control_and_a_row_not_run_says_so(monkeypatch, tmp_path):
    anchor = _study({"noaug": [10.0, 10.0, 10.0], "pa-4x": [9.0, 10.0, 11.0]})
    rows = [control_row(Control("anchor", "none", "main", "pa-4x", "physics/prior", ("main", "pa-4x")), anchor, anchor),
            control_row(Control("later", "not yet", "ctl", "pa-4x", None, ("main", "pa-4x")), None, anchor)]
    header, cells = format_rows(rows)
    assert all(len(c) == len(header) for c in cells)
    assert cells[0][2] == "+0.0 ± 10.0 %" and cells[0][5] == "(anchor)" and cells[0][-1] == "78 % / 14.6°"
    assert cells[1][2] == "not run yet"
    assert table_problems("\n".join(table_lines(header, cells))) == []
    figures = capture_figures(monkeypatch)
    plot_controls(rows, tmp_path / "c.png", -5.0, "t")
    assert (tmp_path / "c.png").stat().st_size > 5000
    (ax,) = figures[0].axes
    assert [t.get_text() for t in ax.get_yticklabels()] == ["anchor"]  # rows not run are not drawn
    bars = [p for p in ax.patches]
    assert len(bars) == 2 and sorted(round(b.get_width(), 6) for b in bars) == [0.0, 0.0]
    assert any(line.get_xdata()[0] == -5.0 for line in ax.get_lines())  # the target line


def test_the_script_reads_the_studies_and_names_a_broken_results_file(tmp_path, capsys):
    spec = importlib.util.spec_from_file_location("prior_controls", REPO / "benchmarks" / "prior_controls.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    main = tmp_path / mod.LOCO
    main.mkdir(parents=True)
    (main / "results.json").write_text(json.dumps(_study(
        {"noaug": [10.0, 10.0, 10.0], "poseaugment-4x": [9.0, 9.5, 9.0], "ours-opt-4x": [10.0, 10.0, 10.5],
         "poseaugment-1x": [9.5, 9.5, 9.5]})).replace("physics/prior", mod.PHYS))
    assert mod.main(["--results", str(tmp_path)]) == 0
    out = json.loads((tmp_path / mod.CONTROLS_DIR / "results.json").read_text())
    by_name = {r["name"]: r for r in out["controls"]}
    assert by_name["anchor: PoseAugment 4x (prior)"]["vs_baseline"]["pos_cm"]["mean"] == pytest.approx(-100 * 2.5 / 30)
    # Ours-opt: 0, 0, +5 % against NoAug; the anchor -10, -5, -10 %: +10, +5, +15 points
    stage2 = by_name["stage 2 off"]["vs_anchor"]["pos_cm"]
    assert stage2["mean"] == pytest.approx(10.0) and stage2["std"] == pytest.approx(5.0)
    assert by_name["latent scale 1.0"]["status"] == "not run"
    md = (tmp_path / mod.CONTROLS_DIR / "results.md").read_text()
    assert table_problems(md) == [] and "not run yet" in md
    assert "Where the copies' distance" not in md  # no prior card in this results folder
    sweep = [{"split": split, "latent_scale": sc, "e_pos_cm": 4.9, "d_pos_cm": 0.25 * sc, "e_rot_deg": 16.3,
              "jitter_augmented_100m_s3": 10.0 * sc, "jitter_source_100m_s3": 5.3}
             for split in ("val", "test") for sc in (1.0, 4.0)]
    (tmp_path / "motion_prior.json").write_text(json.dumps(
        {"sweep": sweep, "chosen_latent_scale_on_val": 4.0, "ds2_test_at_chosen": {"e_pos_cm": 1.15, "d_pos_cm": 0.81, "e_rot_deg": 3.7}}))
    assert mod.main(["--results", str(tmp_path)]) == 0
    md = (tmp_path / mod.CONTROLS_DIR / "results.md").read_text()
    assert "| dataset-1 test, scale 4 | 4.90 | 1.00 | 16.3 | 40.0 / 5.3 |" in md and "dataset-1 val" not in md
    assert "| dataset-2 test (held out), scale 4 | 1.15 | 0.81 | 3.7 | – |" in md and table_problems(md) == []
    (main / "results.json").write_text("{ truncated")
    assert mod.main(["--results", str(tmp_path)]) == 2
    assert "results.json" in capsys.readouterr().err
