"""Soak: 10 minutes of replay at 10x speed with drops, corruption, jitter and two disconnects.

A 60-s session (calibration preamble + mixed motion) is looped by the mock device (its own
process) at 10x real time (600 frames/s) with ``--drop 0.01 --corrupt 0.001 --jitter-ms 1`` and
two unplugs of 1 s. The host runs the whole live path: serial source with reconnects, guided
calibration, the estimator (default: the no-network sensor-bone view, since the ONNX model's
~1.5 ms per frame cannot keep 600 frames/s on a shared 2-core machine; ``--model`` to use it),
a VMC sender to a loopback receiver, and the status line. Checked: no crash, counters exact
(device sent = host received + host counted drops), and the process's resident memory after
a 60-s warm-up vs at the end (< 20 MB growth). Writes the ``soak`` section of
``benchmarks/results/stream.json``.

    .venv/bin/python benchmarks/soak_stream.py [--minutes 10] [--speed 10]
"""

from __future__ import annotations

import argparse
import json
import socket
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from benchmarks.bench_stream import RESULTS, load_avg, machine_info  # noqa: E402
from poseaug_stream.utils.atomic import atomic_write_json, read_json_object  # noqa: E402

GOAL_GROWTH_MB = 20.0


def rss_mb() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return float("nan")


class Monitor(threading.Thread):
    """Samples resident memory every ``every_s`` and prints progress."""

    def __init__(self, every_s: float = 5.0):
        super().__init__(daemon=True)
        self.every_s = every_s
        self.samples: list[tuple[float, float, int]] = []
        self.pipeline = None
        self.t0 = time.monotonic()
        self.stop_flag = threading.Event()

    def run(self) -> None:
        while not self.stop_flag.wait(self.every_s):
            frames = self.pipeline.stats.frames if self.pipeline is not None else 0
            self.samples.append((time.monotonic() - self.t0, rss_mb(), frames))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=10.0, help="wall-clock length")
    ap.add_argument("--speed", type=float, default=10.0)
    ap.add_argument("--model", default="none", help="'none' (sensor bones) or an ONNX model")
    ap.add_argument("--warmup-s", type=float, default=60.0)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()

    from poseaug_stream.data.procedural import generate_motion
    from poseaug_stream.stream.inference import load_estimator
    from poseaug_stream.stream.mock.faults import FaultConfig
    from poseaug_stream.stream.mock.harness import run_session
    from poseaug_stream.stream.mock.scenario import capture_session, inertial_frame, random_mounting
    from poseaug_stream.stream.sinks import VmcSink

    session = capture_session([generate_motion("mixed", seconds=46.0, seed=args.seed)], random_mounting(args.seed),
                              inertial_frame(123.0, "z"), seed=args.seed)
    data_s = session.imu.num_frames / session.imu.fps
    total_data_s = args.minutes * 60.0 * args.speed
    loops = int(np.ceil(total_data_s / data_s))
    # two unplugs, at a third and two thirds of the run (device time), 1 s each
    faults = FaultConfig(drop=0.01, corrupt=0.001, jitter_ms=1.0,
                         disconnect_at_s=(total_data_s / 3, 2 * total_data_s / 3), disconnect_for_s=1.0,
                         seed=args.seed)
    receiver = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    receiver.bind(("127.0.0.1", 0))
    receiver.settimeout(0.5)
    bundles = [0]

    def drain():
        while True:
            try:
                receiver.recv(65536)
                bundles[0] += 1
            except socket.timeout:
                continue
            except OSError:
                return

    threading.Thread(target=drain, daemon=True).start()
    monitor = Monitor()

    def started(pipeline):
        monitor.pipeline = pipeline
        monitor.start()

    estimator = load_estimator(args.model)
    load = load_avg()
    print(f"soak: {loops} loops of {data_s:.0f} s at x{args.speed:g} ({args.minutes:g} min), faults {faults}", flush=True)
    rss_start = rss_mb()
    with tempfile.TemporaryDirectory() as tmp:
        rep = run_session(session, tmp, estimator, speed=args.speed, faults=faults, loops=loops, record=False,
                          collect=False, score=False, sinks=[VmcSink("127.0.0.1", receiver.getsockname()[1])],
                          echo=lambda t: print(f"  {t}", flush=True), status_every_s=30.0, name="soak",
                          on_running=started)
    monitor.stop_flag.set()
    receiver.close()
    samples = monitor.samples
    after_warmup = [m for t, m, _ in samples if t >= args.warmup_s]
    base = after_warmup[0] if after_warmup else rss_start
    end = samples[-1][1] if samples else rss_mb()
    s, d = rep["stream"], rep["device"]
    soak = {
        "minutes": args.minutes, "speed": args.speed, "loops": loops, "estimator": rep["estimator"],
        "faults": faults.as_json(), "wall_s": round(rep["wall_s"], 1), "crashed": False,
        "device": {k: d.get(k) for k in ("sent", "written", "dropped", "corrupted_frames", "corrupted_bytes",
                                         "lost_unplugged", "lost_no_host", "tx_dropped", "tx_partial",
                                         "disconnects", "finished")},
        "host": {k: s[k] for k in ("frames", "dropped", "seq_gaps", "filled", "unfilled_gaps", "crc_errors",
                                   "cobs_errors", "length_errors", "torn_frames", "reconnects", "disconnected_s",
                                   "duplicates", "out_of_order", "device_restarts", "latency_p50_ms",
                                   "latency_p99_ms", "latency_max_ms", "rate_hz", "sink_errors")},
        "vmc_bundles_received": bundles[0],
        "accounting": rep["accounting"],
        "memory_mb": {"at_start": round(rss_start, 1), "after_warmup": round(base, 1), "at_end": round(end, 1),
                      "max": round(max([m for _, m, _ in samples] or [end]), 1), "growth": round(end - base, 2),
                      "goal_growth": GOAL_GROWTH_MB, "within_goal": end - base < GOAL_GROWTH_MB,
                      "samples": [(round(t, 1), round(m, 1), f) for t, m, f in samples[:: max(1, len(samples) // 60)]]},
        "load_avg_before": load, "load_avg_after": load_avg(),
    }
    old = read_json_object(RESULTS)
    old["soak"] = soak
    old.setdefault("machine", machine_info())
    atomic_write_json(RESULTS, old)
    print(json.dumps({k: v for k, v in soak.items() if k != "memory_mb"}, indent=1, default=str))
    print(json.dumps({k: v for k, v in soak["memory_mb"].items() if k != "samples"}, indent=1))
    return 0 if soak["accounting"]["exact"] and soak["memory_mb"]["within_goal"] else 1


if __name__ == "__main__":
    sys.exit(main())
