"""``poseaug demo`` end to end, short and fast (the full one is ``make demo``)."""

from __future__ import annotations

import json

from poseaug_stream.cli import main
from poseaug_stream.utils.markdown import find_tables, table_problems


def test_demo_runs_the_live_path_and_reports(tmp_path, capsys):
    code = main(["demo", "--out", str(tmp_path), "--kinds", "walk", "--seconds", "2", "--speed", "8",
                 "--model", "none"])
    assert code == 0
    out = capsys.readouterr().out
    assert "Calibration 1/2" in out and "latency" in out and "sent" in out
    summary = json.loads((tmp_path / "summary.json").read_text())
    live = summary["live"]
    assert live["accounting"]["exact"] and live["accounting"]["sent"] == live["frames_in_session"]
    assert live["calibration"]["max_mounting_error_deg"] < 1.0
    assert live["pose"]["mean"]["live_sip_deg"] >= 0 and live["pose"]["replay_max_abs_diff"] == 0.0
    for name in ("live.png", "live_report.json", "live_recording.npz", "live_calibration.json", "walk_imu.png"):
        assert (tmp_path / name).is_file(), name
    md = (tmp_path / "summary.md").read_text()
    assert "## Live capture" in md
    # the tables render on GitHub: every row has its header's cell count, '|' in cells escaped
    assert table_problems(md, "summary.md") == []
    (table,) = find_tables(md)
    assert len(table.header) == 6 and table.header[4] == r"mean \|acc\| pelvis (m/s²)"
    assert table.rows[0][:2] == ["walk", "120"] and len(table.rows) == 1


def _fake_live(seed: int = 0):
    """A report, collector and session shaped like the demo's, for the live figure alone."""
    from types import SimpleNamespace

    import numpy as np

    from poseaug_stream.body.rotations import axis_angle_to_matrix

    rng = np.random.default_rng(seed)
    segments = [("align", 0, 420), ("tpose", 420, 840), ("walk_s0", 840, 1440), ("stairs_up_s1", 1440, 2040),
                ("jumping_jacks_s2", 2040, 2640)]
    truth = axis_angle_to_matrix(rng.normal(scale=0.3, size=(2640, 24, 3)))
    idx = np.arange(720, 2640)
    local = axis_angle_to_matrix(rng.normal(scale=0.05, size=(len(idx), 24, 3))) @ truth[idx]
    offline = axis_angle_to_matrix(rng.normal(scale=0.05, size=(2640, 24, 3))) @ truth
    collect = SimpleNamespace(index=list(idx), local=list(local), latency_s=list(rng.uniform(1e-3, 6e-3, len(idx))))
    session = SimpleNamespace(imu=SimpleNamespace(fps=60.0), truth_local=truth, segments=segments)
    report = {"estimator": "onnx:transpose_online.onnx", "speed": 1.0,
              "pose": {"mean": {"live_sip_deg": 5.1, "offline_sip_deg": 5.2}, "_offline": offline},
              "stream": {"rate_hz": 60.0, "latency_p50_ms": 2.1, "latency_p99_ms": 5.9, "crc_errors": 0,
                         "reconnects": 0},
              "accounting": {"sent": 2640, "received": 2640, "dropped": 0, "exact": True},
              "calibration": {"mounting_error_deg": {"pelvis": 0.3, "head": 0.2}}}
    return report, collect, session


def test_live_figure_names_segments_clear_of_the_legend_and_says_what_sip_is():
    from poseaug_stream.demo import live_figure

    report, collect, session = _fake_live()
    fig = live_figure(report, collect, session)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    ax = fig.axes[0]
    legend = ax.get_legend().get_window_extent(renderer)
    names = {t.get_text(): t.get_window_extent(renderer) for t in ax.texts}
    assert set(names) == {"align", "tpose", "walk_s0", "stairs_up_s1", "jumping_jacks_s2"}
    for name, box in names.items():
        assert not box.overlaps(legend), f"legend covers the segment label {name!r}"
        assert not box.overlaps(ax.title.get_window_extent(renderer)), f"title covers {name!r}"
    title = ax.get_title()
    assert "SIP error: mean global rotation error of the upper arms and thighs" in title
    assert "live 5.1 deg, offline 5.2 deg" in title and ax.get_ylabel() == "SIP error (deg)"
