"""``poseaug_stream.utils.machine``: a benchmark's goal says how loaded the machine was, and that
goals are judged on a quiet machine."""

from __future__ import annotations

import pytest

from poseaug_stream.utils import machine
from poseaug_stream.utils.machine import LoadRecord, judge_goal


def test_a_loaded_machine_is_named_in_the_goal():
    load = LoadRecord(load_average_1m=2.3, usable_cores=2, cpu_share=0.62)
    assert load.quiet is False
    goal = judge_goal({"frames_per_s_per_core_min": 600.0, "met": False}, load)
    assert goal["met"] is False and goal["frames_per_s_per_core_min"] == 600.0
    assert goal["machine_quiet"] is False
    assert goal["judged_on"] == "a quiet machine (1-min load average <= 0.5 per usable core before the run, " \
                                "the timed process got >= 90% of a core)"
    assert goal["load"] == {"load_average_1m": 2.3, "usable_cores": 2, "cpu_share": 0.62}
    assert goal["note"] == ("measured under load (1-min load average 2.30 on 2 usable cores before the run; the "
                            "timed process got 62% of a core): goals are judged on a quiet machine, re-run with "
                            "nothing else running before reading 'met'")


def test_a_quiet_machine_says_so():
    load = LoadRecord(load_average_1m=0.3, usable_cores=2, cpu_share=0.99)
    assert load.quiet is True
    goal = judge_goal({"met": True}, load)
    assert goal["machine_quiet"] is True
    assert goal["note"] == ("measured on a quiet machine (1-min load average 0.30 on 2 usable cores before the run; "
                            "the timed process got 99% of a core)")


@pytest.mark.parametrize("load_1m, share, quiet", [
    (1.0, 0.95, True),     # one other busy process on two cores: ours still had a core
    (1.2, 0.95, False),    # more than half of the cores busy before the run
    (0.1, 0.80, False),    # the timed process waited for a core 20% of the time
    (None, 0.95, True),    # no load average (not Linux): the CPU share alone decides
    (0.1, None, True),     # no CPU share measured: the load average alone decides
    (None, None, None),    # nothing known: not claimed either way
])
def test_quiet_needs_both_signals_that_are_known(load_1m, share, quiet):
    assert LoadRecord(load_1m, 2, share).quiet is quiet


def test_unknown_load_is_said_not_guessed():
    goal = judge_goal({"met": False}, LoadRecord(None, 4, None))
    assert goal["machine_quiet"] is None
    assert goal["note"] == ("load unknown (no load average or CPU share): goals are judged on a quiet machine, "
                            "re-run with nothing else running before reading 'met'")


def test_current_reads_this_machine(monkeypatch):
    monkeypatch.setattr(machine.os, "getloadavg", lambda: (1.5, 1.0, 0.5))
    rec = LoadRecord.current(cpu_share=0.5)
    assert rec.load_average_1m == 1.5 and rec.cpu_share == 0.5
    assert rec.usable_cores == machine.usable_cores() >= 1


def test_cpu_share_is_cpu_time_over_wall_time():
    assert machine.cpu_share(cpu_s=0.8, wall_s=1.0) == pytest.approx(0.8)
    assert machine.cpu_share(cpu_s=0.8, wall_s=0.0) is None
