"""Start-up of the live side: time to the first pose, memory of a streaming process, ``--help``.

Usage::

    .venv/bin/python benchmarks/bench_startup.py [--repeats 5] [--out benchmarks/results/startup.json]

Each figure is the median of ``--repeats`` fresh processes, against a baseline measured in the
same run: the same process with ``import torch`` first, which is what loading the shipped model
cost before the ONNX runtime left ``mocap/`` (issue 18). Timed from just before the process is
spawned (CLOCK_MONOTONIC, shared by all processes) to:

* ``first_pose``: the default model (``stream.inference.load_estimator(None)``) has returned its
  first pose for a frame of the shipped replay stream;
* ``help``: ``poseaug --help`` has exited;

and ``stream_rss``: the peak resident memory of ``poseaug stream --replay FILE --seconds 3`` (a
generated IMU file, default model, as fast as the file plays), from ``wait4``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from poseaug_stream.utils.atomic import atomic_write_json  # noqa: E402
from poseaug_stream.utils.machine import LoadRecord, cpu_model  # noqa: E402

GOALS = {"first_pose_s": 1.0, "stream_rss_mb": 150.0, "help_s": 0.3}  # issue 18

FIRST_POSE = """
import sys, time
{prelude}
import numpy as np
from poseaug_stream.stream.inference import load_estimator
est = load_estimator(None)
frame = np.zeros(72, np.float32); frame[36:] = np.tile(np.eye(3, dtype=np.float32).ravel(), 4)
est.step(frame)
print(time.monotonic(), type(est).__name__)
"""


def _first_pose_s(prelude: str) -> float:
    t0 = time.monotonic()
    out = subprocess.run([sys.executable, "-c", FIRST_POSE.format(prelude=prelude)], capture_output=True, text=True,
                         check=True, timeout=120)
    stamp, kind = out.stdout.split()
    if kind != "OnnxPoseEstimator":
        raise SystemExit(f"the default model did not load (got {kind}): is models/*.onnx there?")
    return float(stamp) - t0


def _help_s(prelude: str) -> float:
    code = f"{prelude}\nfrom poseaug_stream.cli import main\ntry:\n    main(['--help'])\nexcept SystemExit:\n    pass"
    t0 = time.monotonic()
    subprocess.run([sys.executable, "-c", code], capture_output=True, check=True, timeout=60)
    return time.monotonic() - t0


def _stream_rss_mb(prelude: str, replay: Path) -> float:
    code = (f"{prelude}\nimport sys\nfrom poseaug_stream.cli import main\n"
            f"sys.exit(main(['stream', '--replay', {str(replay)!r}, '--seconds', '3', '--quiet']))")
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise SystemExit(f"poseaug stream failed: {proc.stderr.read().decode()[-500:]}")
    return usage.ru_maxrss / 1024.0  # KiB on Linux


def _replay_file(folder: Path) -> Path:
    from poseaug_stream.data.procedural import generate_motion
    from poseaug_stream.data.imu_sequence import save_imu
    from poseaug_stream.imu.synth import synthesize_imu

    path = folder / "walk_imu.npz"
    save_imu(path, synthesize_imu(generate_motion("walk", seconds=5.0, seed=0)))
    return path


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--out", type=Path, default=HERE / "results" / "startup.json")
    args = ap.parse_args(argv)
    load = LoadRecord.current()
    preludes = {"now": "", "with_torch": "import torch"}
    result: dict = {"benchmark": "startup", "command": "python benchmarks/bench_startup.py", "repeats": args.repeats,
                    "machine": {"cpu_model": cpu_model(), **load.as_json()}, "goals": GOALS}
    with tempfile.TemporaryDirectory(prefix="poseaug_startup_") as tmp:
        replay = _replay_file(Path(tmp))
        for name, prelude in preludes.items():
            result[name] = {
                "first_pose_s": statistics.median(_first_pose_s(prelude) for _ in range(args.repeats)),
                "help_s": statistics.median(_help_s(prelude) for _ in range(args.repeats)),
                "stream_rss_mb": statistics.median(_stream_rss_mb(prelude, replay) for _ in range(args.repeats)),
            }
    now, base = result["now"], result["with_torch"]
    result["ratios_vs_with_torch"] = {k: round(now[k] / base[k], 3) for k in now}
    result["goals_met"] = {k: now[k] < v for k, v in GOALS.items()}
    atomic_write_json(args.out, result)
    print(json.dumps({k: result[k] for k in ("now", "with_torch", "goals_met")}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
