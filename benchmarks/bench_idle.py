"""How much slower a short burst of work runs after the core idled (issue 19's live latency).

A 60 Hz loop works ~1-3 ms and then waits ~14 ms for the next frame. This measures, on this
machine, what that wait costs the next burst, apart from our code: a float32 matrix-vector
product the size of the online TransPose's LSTM weights (10 MB, more than a core's cache), and
one that fits the core's cache (0.5 MB, repeated to the same multiply-adds), each run after a
gap of 0 (back to back), 0.5, 2 and 16.6 ms, the gap spent sleeping or spinning. Every row is a
ratio to the back-to-back time of the same product in the same run (medians, interleaved).
Writes ``benchmarks/results/idle.json``.

    .venv/bin/python benchmarks/bench_idle.py [--bursts 120]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from benchmarks.bench_stream import load_avg, machine_info  # noqa: E402
from poseaug_stream.utils.atomic import atomic_write_json  # noqa: E402

RESULTS = REPO / "benchmarks" / "results" / "idle.json"
GAPS_S = (0.0, 0.0005, 0.002, 0.0166)
#: name -> (matrix side, products per burst): both ~2.5 M multiply-adds, the LSTMs' per frame
SIZES = {"10 MB (LSTM weights, float32)": (1600, 1), "0.5 MB (fits the core's cache)": (360, 19)}


def _spin(seconds: float) -> None:
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        pass


def _burst_ms(w: np.ndarray, v: np.ndarray, reps: int) -> float:
    t0 = time.perf_counter()
    for _ in range(reps):
        w @ v
    return (time.perf_counter() - t0) * 1e3


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bursts", type=int, default=120, help="bursts per (size, gap, wait) cell")
    args = ap.parse_args()
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy's BLAS spins threads up (if not yet)
    rng = np.random.default_rng(0)
    results = {"machine": machine_info(), "date": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
               "command": f"python benchmarks/bench_idle.py --bursts {args.bursts}", "load_avg_before": load_avg(),
               "gaps_ms": [g * 1e3 for g in GAPS_S], "cells": []}
    for name, (n, reps) in SIZES.items():
        w = rng.normal(size=(n, n)).astype(np.float32)
        v = rng.normal(size=n).astype(np.float32)
        times: dict[tuple[str, float], list[float]] = {}
        for _ in range(args.bursts):  # interleaved: every cell sees the same drift of the host
            for wait in ("sleep", "spin"):
                for gap in GAPS_S:
                    (_spin if wait == "spin" else time.sleep)(gap)
                    times.setdefault((wait, gap), []).append(_burst_ms(w, v, reps))
        base = float(np.median(times[("spin", 0.0)][5:] + times[("sleep", 0.0)][5:]))
        for (wait, gap), t in times.items():
            med = float(np.median(t[5:]))
            results["cells"].append({"size": name, "wait": wait, "gap_ms": gap * 1e3, "burst_p50_ms": round(med, 4),
                                     "ratio_to_back_to_back": round(med / base, 3)})
    results["load_avg_after"] = load_avg()
    atomic_write_json(RESULTS, results)
    print(json.dumps(results["cells"], indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
