"""``poseaug demo``: the end-to-end demo on built-in generated data (no dataset, no hardware)."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(groups) -> None:
    p = groups.command("demo", "end-to-end demo: generated motion -> virtual IMUs -> mock device on a pty -> "
                               "live calibration, ONNX TransPose, latency and pose error")
    p.add_argument("--out", type=Path, default=Path("demo_out"), help="output folder (default demo_out)")
    p.add_argument("--seconds", type=float, default=10.0, help="seconds of motion per kind (default 10)")
    p.add_argument("--kinds", default="walk,stairs_up,jumping_jacks", help="comma-separated generated kinds")
    p.add_argument("--seed", type=int, default=0, help="seed of the generated motion, IMU noise and sensor mounting (default 0)")
    p.add_argument("--speed", type=float, default=1.0, help="live replay speed (1 = real time)")
    p.add_argument("--model", default=None, help="ONNX model (default models/transpose_online_captured.onnx: CC BY-NC 4.0; "
                   "models/transpose_online.onnx: generated motion only)")
    p.add_argument("--no-live", action="store_true", help="skip the live part (offline motion and IMU only)")
    p.add_argument("--realtime", action="store_true", help="real-time scheduling for the capture loop (SCHED_FIFO)")
    p.set_defaults(func=_demo)


def _demo(args: argparse.Namespace) -> int:
    from poseaug_stream.demo import run_demo

    summary = run_demo(args.out, kinds=[k for k in args.kinds.split(",") if k], seconds=args.seconds, seed=args.seed,
                       live=not args.no_live, speed=args.speed, model=args.model,
                       echo=lambda text: print(text, flush=True), realtime=args.realtime)
    print(summary["text"])
    return 0
