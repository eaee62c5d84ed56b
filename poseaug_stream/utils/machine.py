"""What machine a measurement ran on, for benchmark and study results, and how busy it was.

A speed goal ("600 frames/s per core") is a claim about the code on a quiet machine; on a shared
machine the same code misses it. :func:`judge_goal` puts the load next to every goal verdict so
that a ``"met": false`` measured under load says so itself.
"""

from __future__ import annotations

import os
import platform
from dataclasses import dataclass
from pathlib import Path
from typing import Any

# Quiet: at most half the usable cores busy before the run (one other busy process on two cores
# still leaves ours a core), and the timed process ran for >= 90% of its wall time (it did not
# wait for a core). Both are what the committed benchmark results were measured under.
QUIET_LOAD_PER_CORE = 0.5
QUIET_CPU_SHARE = 0.9
QUIET_MACHINE = (f"a quiet machine (1-min load average <= {QUIET_LOAD_PER_CORE:g} per usable core before the run, "
                 f"the timed process got >= {QUIET_CPU_SHARE:.0%} of a core)")


def cpu_model() -> str:
    """The CPU's model name from ``/proc/cpuinfo``, else what ``platform`` knows."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def usable_cores() -> int:
    """Cores this process may run on (its affinity mask), else all of them."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def load_average_1m() -> float | None:
    """The 1-minute load average, or None where the OS has none."""
    try:
        return float(os.getloadavg()[0])
    except (AttributeError, OSError):
        return None


def cpu_share(cpu_s: float, wall_s: float) -> float | None:
    """CPU time over wall time of a timed part (1.0: a single thread had a core to itself)."""
    return cpu_s / wall_s if wall_s > 0 else None


@dataclass(frozen=True)
class LoadRecord:
    """How busy the machine was around a measurement; None where not known."""

    load_average_1m: float | None   # taken before the run, so it is the other work's load
    usable_cores: int
    cpu_share: float | None         # of the timed process over the timed part, see :func:`cpu_share`

    @classmethod
    def current(cls, cpu_share: float | None = None) -> "LoadRecord":
        return cls(load_average_1m(), usable_cores(), cpu_share)

    @property
    def quiet(self) -> bool | None:
        """Whether every known signal says quiet; None when neither is known."""
        checks = []
        if self.load_average_1m is not None:
            checks.append(self.load_average_1m <= QUIET_LOAD_PER_CORE * max(self.usable_cores, 1))
        if self.cpu_share is not None:
            checks.append(self.cpu_share >= QUIET_CPU_SHARE)
        return all(checks) if checks else None

    def describe(self) -> str:
        parts = []
        if self.load_average_1m is not None:
            parts.append(f"1-min load average {self.load_average_1m:.2f} on {self.usable_cores} usable cores "
                         f"before the run")
        if self.cpu_share is not None:
            parts.append(f"the timed process got {self.cpu_share:.0%} of a core")
        return "; ".join(parts)

    def as_json(self) -> dict[str, Any]:
        return {"load_average_1m": self.load_average_1m, "usable_cores": self.usable_cores,
                "cpu_share": self.cpu_share}


def judge_goal(goal: dict[str, Any], load: LoadRecord) -> dict[str, Any]:
    """``goal`` (its thresholds and ``met``) with the load it was measured under and a one-line
    ``note`` saying whether ``met`` can be read as a verdict on the code."""
    quiet = load.quiet
    retry = "goals are judged on a quiet machine, re-run with nothing else running before reading 'met'"
    if quiet is None:
        note = f"load unknown (no load average or CPU share): {retry}"
    elif quiet:
        note = f"measured on a quiet machine ({load.describe()})"
    else:
        note = f"measured under load ({load.describe()}): {retry}"
    return {**goal, "judged_on": QUIET_MACHINE, "machine_quiet": quiet, "load": load.as_json(), "note": note}
