"""``poseaug physics optimize``, ``poseaug plot forces`` and ``poseaug bench physics``."""

from __future__ import annotations

import json

import pytest

from poseaug_stream.cli import main
from poseaug_stream.data.motion import load_motion, save_motion


@pytest.fixture
def walk_file(tmp_path):
    from poseaug_stream.data.procedural import generate_motion

    path = tmp_path / "walk.npz"
    save_motion(path, generate_motion("walk", seconds=1.0, seed=0))
    return path


def test_optimize_report_and_plot(walk_file, tmp_path, capsys):
    out, report, png = tmp_path / "opt.npz", tmp_path / "r.json", tmp_path / "f.png"
    assert main(["physics", "optimize", str(walk_file), "-o", str(out), "--report-json", str(report)]) == 0
    r = json.loads(report.read_text())
    for key in ("jitter_in", "jitter_out", "frames_per_s", "fallback_frames"):
        assert key in r
    assert r["fallback_frames"] == 0 and r["frames"] == 60
    assert "reaction_forces_n" in load_motion(out).extras
    assert main(["plot", "forces", str(out), "-o", str(png), "--frames", "10,40"]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    capsys.readouterr()


def test_bad_inputs_are_one_line_errors(walk_file, tmp_path, capsys):
    assert main(["plot", "forces", str(walk_file), "-o", str(tmp_path / "f.png")]) == 2
    assert "reaction_forces_n" in capsys.readouterr().err
    cfg = tmp_path / "c.toml"
    cfg.write_text("[physics]\nmu = -1\n")
    assert main(["physics", "optimize", str(walk_file), "-o", str(tmp_path / "o.npz"), "--config", str(cfg)]) == 2
    assert "mu" in capsys.readouterr().err


def test_bench_physics_json(capsys):
    assert main(["bench", "physics", "--json", "--seconds", "0.5"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert {"ours_fps", "reference_fps", "ratio"} <= set(r)
    assert r["ratio"] > 1.0
    assert r["max_joint_position_diff_m"] < 1e-6


def test_batch_and_the_augment_hook(walk_file, tmp_path, capsys):
    import argparse

    from poseaug_stream.commands.physics import add_physics_options, run_physics

    out_dir = tmp_path / "out"
    report = tmp_path / "b.json"
    args = ["physics", "batch", str(walk_file), "-o", str(out_dir), "--executor", "serial", "--no-progress",
            "--report-json", str(report)]
    assert main(args) == 0
    assert json.loads(report.read_text())["sequences"] == 1
    capsys.readouterr()
    assert main(args) == 0                                   # resumed: nothing left to do
    again = json.loads(report.read_text())
    assert again["skipped"] == 1 and again["frames_per_s"] is None  # no speed measured: null, not NaN
    printed = capsys.readouterr().out
    assert "nan" not in printed and "nothing optimised in this run" in printed
    # The hook a stage 1 command calls on the files it wrote (in place, resumable).
    p = argparse.ArgumentParser()
    add_physics_options(p)
    d = run_physics([walk_file], p.parse_args(["--physics-executor", "serial"]), progress=False)
    assert d["sequences"] == 1 and d["skipped"] == 0 and not d["failed"]
    assert "physics_fallback" in load_motion(walk_file).extras
    capsys.readouterr()


def test_qp_solver_option(walk_file, tmp_path, capsys):
    from poseaug_stream.augment.physics.config import QP_SOLVERS
    from poseaug_stream.cli import build_parser

    out, report = tmp_path / "opt.npz", tmp_path / "r.json"
    assert main(["physics", "optimize", str(walk_file), "-o", str(out), "--report-json", str(report),
                 "--qp-solver", "proxqp"]) == 0
    r = json.loads(report.read_text())
    assert r["qp_solver"] == r["config"]["qp_solver"] == "proxqp"
    assert main(["physics", "optimize", str(walk_file), "-o", str(out), "--report-json", str(report)]) == 0
    assert json.loads(report.read_text())["qp_solver"] == "daqp"
    # The option's choices are the config's names (kept literal so the parser imports nothing heavy).
    parser = build_parser()
    for name in QP_SOLVERS:
        args = parser.parse_args(["physics", "batch", "a.npz", "-o", "out", "--qp-solver", name])
        assert args.qp_solver == name
    with pytest.raises(SystemExit):
        parser.parse_args(["physics", "optimize", "a.npz", "-o", "b.npz", "--qp-solver", "cvxopt"])
    assert "invalid choice: 'cvxopt'" in capsys.readouterr().err
