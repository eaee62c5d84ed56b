"""``poseaug bench physics``'s goal names the machine's load (a goal is judged on a quiet machine)."""

from __future__ import annotations

import pytest

pytest.importorskip("pinocchio", reason="package missing: pinocchio (physics extra)")

from poseaug_stream.augment.physics import bench  # noqa: E402
from poseaug_stream.utils import machine  # noqa: E402


def test_goal_under_load_says_the_load_and_where_goals_are_judged(monkeypatch):
    monkeypatch.setattr(machine.os, "getloadavg", lambda: (7.5, 3.0, 1.0))
    r = bench.run_benchmark(seconds=0.5)
    goal = r["goal"]
    assert goal["frames_per_s_per_core_min"] == bench.GOAL_FPS
    assert goal["met"] is (r["ours_fps"] >= bench.GOAL_FPS)
    assert goal["met_by_cpu_time"] is (r["ours_cpu_fps"] >= bench.GOAL_FPS)
    assert goal["machine_quiet"] is False
    assert goal["load"]["load_average_1m"] == 7.5
    assert 0.0 < goal["load"]["cpu_share"] <= 1.5
    assert goal["note"].startswith("measured under load (1-min load average 7.50 on ")
    assert "goals are judged on a quiet machine" in goal["note"]
