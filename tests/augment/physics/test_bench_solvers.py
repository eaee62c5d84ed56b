"""The QP solver comparison of ``benchmarks/bench_physics.py`` (structure and solutions, no
timings): every solver on the same motion, ratios against ProxQP from the same run, the profile
phases, and the BENCHMARKS.md rows built from its JSON."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from poseaug_stream.augment.physics import bench


@pytest.fixture(scope="module")
def result():
    motions = bench.solver_motions(None, seconds=0.5)
    return bench.run_solver_benchmark(motions, repeats=2, solvers=("daqp", "proxqp"))


def test_solver_comparison_is_one_run_against_proxqp(result):
    assert result["default_solver"] == "daqp" and result["baseline_solver"] == "proxqp"
    (m,) = result["motions"]
    assert m["frames"] == 30 and set(m["solvers"]) == {"daqp", "proxqp"}
    base, daqp = m["solvers"]["proxqp"], m["solvers"]["daqp"]
    assert base["cpu_ratio_vs_proxqp"] == 1.0 and base["max_force_diff_n"] == 0.0
    # Same solutions: DAQP within 1e-6 m and 0.01 N of ProxQP, and closer to the exact ones.
    assert daqp["max_joint_position_diff_m"] < 1e-6 and daqp["max_force_diff_n"] < 0.01
    assert daqp["max_force_diff_vs_exact_n"] <= base["max_force_diff_vs_exact_n"]
    assert daqp["fallback_frames"] == 0 and daqp["mean_iterations"] > 0
    phases = daqp["profile_cpu_us_per_frame"]
    assert set(phases) == {"reference", "dynamics", "assembly", "solve", "recover", "loop"}
    assert all(v > 0 for v in phases.values())
    assert result["goal"]["frames_per_s_per_core_min"] == bench.SOLVER_GOAL_FPS
    assert result["machine"]["daqp"] is not None and result["load_average_before"] is not None


def test_solver_comparison_needs_its_baseline():
    with pytest.raises(ValueError, match="baseline or default"):
        bench.run_solver_benchmark(bench.solver_motions(None, seconds=0.5), repeats=1, solvers=("daqp",))


def test_captured_clip_is_imported_when_present(tmp_path):
    assert len(bench.solver_motions(tmp_path / "absent.bvh", seconds=0.5)) == 1


def test_rows_in_benchmarks_md(result):
    sys.path.insert(0, str(Path(__file__).resolve().parents[3] / "benchmarks"))
    try:
        import report
    finally:
        sys.path.pop(0)
    rows = report._physics_qp(result)
    assert rows[0][0].endswith("solver daqp (default)")
    assert "1.00x proxqp" in rows[1][2] and "baseline" in rows[1][0]
    assert rows[2][0].endswith("where a frame's time goes with daqp") and rows[2][1].endswith(" us")
    assert rows[3][0] == "goal: stage 2 >= 1500 frames/s per core"
    assert "bench_physics_qp.json" in report.FORMATTERS


def test_todays_code_runs_in_the_same_rotation():
    """A stand-in for the child process running the former code: one call per repetition, and
    every solver gets its ratio to it and its distance to its poses and forces."""
    motions = bench.solver_motions(None, seconds=0.5)
    calls = []

    def today(motion):
        calls.append(motion.name)
        return {"wall_s": 10.0, "cpu_s": 10.0, "positions": motion.forward_kinematics()[1],
                "forces": np.zeros((motion.num_frames, 23, 3))}

    r = bench.run_solver_benchmark(motions, repeats=3, solvers=("daqp", "proxqp"), today=today)
    assert calls == [motions[0].name] * 3
    (m,) = r["motions"]
    assert m["today"]["cpu_frames_per_s"] == pytest.approx(m["frames"] / 10.0)
    d = m["solvers"]["daqp"]
    assert d["cpu_ratio_vs_today"] > 1.0         # 10 s of CPU for 30 frames is slower than any solver
    f = d["max_force_diff_vs_today_n"]           # vs zero forces: the largest force component
    assert f > 10.0 and d["max_joint_position_diff_vs_today_m"] > 0.0


def test_rows_name_what_todays_code_was(result):
    """The 'today' row says which code the --today-ref commit is (its note), the profile row
    what the assembly phase covers; results written before the notes existed keep the old text."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[3] / "benchmarks"))
    try:
        import report
    finally:
        sys.path.pop(0)
    r = {**result, "today_ref": "abc1234", "today_note": "DAQP, the assembly before the bordered Gram",
         "assembly_note": "bordered Gram product, its Cholesky, rows"}
    m = r["motions"][0]
    r["motions"] = [{**m, "today": {"frames_per_s": 500.0, "cpu_frames_per_s": 600.0,
                                    "max_joint_position_diff_vs_exact_m": 1e-9, "max_force_diff_vs_exact_n": 1e-3}}]
    labels = {row[0]: row for row in report._physics_qp(r)}
    today = labels[f"{m['motion']}: today's stage 2 (abc1234: DAQP, the assembly before the bordered Gram; baseline)"]
    assert today[1].startswith("600 frames/s per core")
    profile = labels[f"{m['motion']}: where a frame's time goes with daqp"]
    assert "assembly: bordered Gram product, its Cholesky, rows;" in profile[2]
    old = {k: v for k, v in r.items() if k not in ("today_note", "assembly_note")}
    assert any("(abc1234: ProxQP, former assembly; baseline)" in row[0] for row in report._physics_qp(old))
    assert any("assembly: objective, Schur complement, rows;" in row[2] for row in report._physics_qp(old))
