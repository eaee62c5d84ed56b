"""Arguments and main of the mock device (shared by ``poseaug mock-device`` and ``python -m``)."""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import tempfile
from pathlib import Path

from poseaug_stream.errors import InputError

log = logging.getLogger(__name__)
DEFAULT_LINK = "/tmp/poseaug-tty"
MAX_RATE_HZ = 1000  # the mock and the C virtual_device refuse more (device.MAX_RATE_HZ)


def add_arguments(p: argparse.ArgumentParser) -> None:
    from poseaug_stream.commands.argtypes import non_negative, non_negative_int, number, positive, probability

    p.add_argument("--replay", required=True, type=Path,
                   help="IMU file to play: ImuSequence .npz, stream recording .npz, .pimu, or raw capture")
    p.add_argument("--link", default=DEFAULT_LINK, help=f"symlink to the pty to create (default {DEFAULT_LINK})")
    p.add_argument("--rate", type=number(0.0, MAX_RATE_HZ, lo_open=True, name="rate"), default=None, metavar="HZ",
                   help=f"frames per second of device time, up to {MAX_RATE_HZ} (default: the file's rate)")
    p.add_argument("--speed", type=positive, default=1.0, help="playback speed factor (1 = real time, 10 = 10x)")
    p.add_argument("--loops", type=non_negative_int, default=1, help="play the file N times (0 = forever)")
    p.add_argument("--seconds", type=positive, default=None, metavar="S",
                   help="stop after S seconds of device time")
    p.add_argument("--drop", type=probability, default=0.0, metavar="P",
                   help="probability of dropping each IMU frame, in [0, 1)")
    p.add_argument("--corrupt", type=probability, default=0.0, metavar="P",
                   help="probability of corrupting each byte of an IMU frame, in [0, 1)")
    p.add_argument("--jitter-ms", type=non_negative, default=0.0, metavar="MS",
                   help="write each frame up to MS milliseconds late")
    p.add_argument("--disconnect-at", type=non_negative, action="append", default=[], metavar="S",
                   help="unplug the device at S seconds of device time (repeatable)")
    p.add_argument("--disconnect-for", type=positive, default=1.0, metavar="S",
                   help="seconds each unplug lasts (default 1)")
    # beyond +-10 % the device would not pass for a crystal-clocked one: the host's drift estimate
    # is meant for tens to hundreds of ppm
    p.add_argument("--clock-drift-ppm", type=number(-1e5, 1e5, name="ppm"), default=0.0, metavar="PPM",
                   help="device clock rate error in parts per million (within +-100000)")
    p.add_argument("--status-every", type=non_negative, default=1.0, metavar="S",
                   help="seconds of device time between status frames (0 = none)")
    p.add_argument("--start-seq", type=number(0, 0xFFFF, integer=True, name="seq"), default=0, metavar="SEQ",
                   help="sequence number of the first frame, 0..65535 (the wire's seq is 16-bit)")
    p.add_argument("--seed", type=int, default=0, help="seed of the fault injection")
    p.add_argument("--stats-json", type=Path, default=None, help="write the device's counters here at the end")
    p.add_argument("--writer", choices=("python", "c"), default="python",
                   help="python: this package's encoder (faults supported); c: firmware_protocol's virtual_device")
    p.add_argument("--virtual-device", type=Path, default=None, help="path of the C virtual_device binary")


def run(args: argparse.Namespace) -> int:
    from poseaug_stream.stream.mock.device import MockDevice, MockDeviceConfig, write_stats
    from poseaug_stream.stream.mock.faults import FaultConfig
    from poseaug_stream.stream.mock.files import load_replay

    imu = load_replay(args.replay)
    try:
        faults = FaultConfig(drop=args.drop, corrupt=args.corrupt, jitter_ms=args.jitter_ms,
                             disconnect_at_s=tuple(args.disconnect_at), disconnect_for_s=args.disconnect_for,
                             seed=args.seed)
    except ValueError as exc:
        raise InputError(None, "faults", str(exc)) from None
    if args.writer == "c":
        return _run_c(args, imu, faults)
    cfg = MockDeviceConfig(link=args.link, rate_hz=args.rate, speed=args.speed, loops=args.loops,
                           duration_s=args.seconds, start_seq=args.start_seq, status_every_s=args.status_every,
                           clock_drift_ppm=args.clock_drift_ppm, faults=faults)
    dev = MockDevice(imu, cfg)
    signal.signal(signal.SIGTERM, lambda *a: dev.stop())
    path = dev.open()
    print(f"mock device: {imu.num_frames} frames of {len(imu.sites)} sensors at {dev.rate_hz:g} Hz x{args.speed:g} "
          f"on {path} -> {dev.port}", file=sys.stderr, flush=True)
    try:
        stats = dev.run()
    except KeyboardInterrupt:
        dev.stop()
        stats = dev.stats
    if args.stats_json:
        write_stats(args.stats_json, stats, {"rate_hz": dev.rate_hz, "speed": args.speed, "faults": faults.as_json(),
                                             "writer": "python"})
    print(f"mock device: sent {stats.generated} IMU frames ({stats.written} written, {stats.dropped} dropped, "
          f"{stats.corrupted_frames} corrupted, {stats.lost_unplugged + stats.lost_no_host} lost offline, "
          f"{stats.disconnects} disconnects)", file=sys.stderr)
    return 0


def _run_c(args, imu, faults) -> int:
    from poseaug_stream.stream.mock.virtual_device import VirtualDeviceProcess
    from poseaug_stream.stream.protocol.recording import recording_from_imu_sequence, save_recording

    if faults.any:
        raise InputError(None, "writer", "fault injection needs --writer python (virtual_device plays clean)")
    if args.rate is not None:
        raise InputError(None, "rate", "--writer c plays the recording at its own rate")
    with tempfile.TemporaryDirectory() as tmp:
        rec = args.replay if args.replay.suffix == ".pimu" else Path(tmp) / "replay.pimu"
        if rec != args.replay:
            save_recording(rec, recording_from_imu_sequence(imu))
        vd = VirtualDeviceProcess(rec, link=args.link, binary=args.virtual_device, speed=args.speed,
                                  loops=args.loops, start_seq=args.start_seq)
        path = vd.start()
        print(f"mock device (C virtual_device): {imu.num_frames} frames on {path} -> {vd.port}", file=sys.stderr,
              flush=True)
        try:
            code = vd.wait()
        except KeyboardInterrupt:
            code = 130
        finally:
            vd.stop()
    return 0 if code == 0 else 1


def main(argv: list[str] | None = None) -> int:
    # no option prefixes, as the poseaug command: a script's --loop must not silently mean --loops
    parser = argparse.ArgumentParser(prog="python -m poseaug_stream.stream.mock", allow_abbrev=False,
                                     description="play an IMU file through the protocol on a pty")
    add_arguments(parser)
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    try:
        return run(args)
    except InputError as exc:
        print(f"mock-device: error: {exc}", file=sys.stderr)
        return 2
