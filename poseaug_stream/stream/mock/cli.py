"""Arguments and main of the mock device (shared by ``poseaug mock-device`` and ``python -m``).

Three writers: this package's encoder (``--writer python``, the default, with fault injection),
the C ``virtual_device`` (``--writer c``), and the real firmware on an emulated Cortex-M3
(``--qemu``, :mod:`.qemu`), which streams its own motion table from flash.
"""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import tempfile
from pathlib import Path

from poseaug_stream.errors import InputError
from poseaug_stream.stream.protocol_table import POSEAUG

log = logging.getLogger(__name__)
DEFAULT_LINK = "/tmp/poseaug-tty"
MAX_RATE_HZ = int(POSEAUG.max_rate_hz)  # the mock and the C virtual_device refuse more (device.MAX_RATE_HZ)


def add_arguments(p: argparse.ArgumentParser) -> None:
    from poseaug_stream.commands.argtypes import non_negative, non_negative_int, number, positive, probability

    p.add_argument("--replay", type=Path, default=None,
                   help="IMU file to play: ImuSequence .npz, stream recording .npz, .pimu, or raw capture "
                        "(required unless --qemu)")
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
    p.add_argument("--drop-commands", type=non_negative_int, default=0, metavar="N",
                   help="lose the first N commands from the host (resends included): no effect, no ack")
    p.add_argument("--boot-idle", action="store_true",
                   help="stream only after the host's cmd_start, as the firmware does (default: from the host's open)")
    p.add_argument("--seed", type=int, default=0, help="seed of the fault injection")
    p.add_argument("--stats-json", type=Path, default=None, help="write the device's counters here at the end")
    p.add_argument("--writer", choices=("python", "c"), default="python",
                   help="python: this package's encoder (faults supported); c: firmware_protocol's virtual_device")
    p.add_argument("--virtual-device", type=Path, default=None, help="path of the C virtual_device binary")
    q = p.add_argument_group("emulated firmware (--qemu)")
    q.add_argument("--qemu", action="store_true",
                   help="boot the firmware of firmware_protocol/qemu on QEMU's mps2-an385 (Cortex-M3) with its UART "
                        "on the pty (builds the image when missing); it streams its own motion table after cmd_start. "
                        "Takes --link, --drop-commands, --seconds (wall time) and --stats-json (the firmware's counters)")
    q.add_argument("--qemu-image", type=Path, default=None, metavar="ELF", help="firmware image to boot instead (built from firmware_protocol/qemu: it must log its boot over "
                        "semihosting)")
    q.add_argument("--icount", type=number(0, 10, integer=True, name="shift"), default=None, metavar="SHIFT",
                   help="QEMU -icount shift=SHIFT: emulated time from the instruction count (deterministic, but slower "
                        "than real time); default off: real-time pacing")


# Options of the Python and C writers, with their defaults: --qemu refuses them when set.
_NOT_WITH_QEMU = (("replay", None), ("rate", None), ("speed", 1.0), ("loops", 1), ("drop", 0.0), ("corrupt", 0.0),
                  ("jitter_ms", 0.0), ("disconnect_at", []), ("disconnect_for", 1.0), ("clock_drift_ppm", 0.0),
                  ("status_every", 1.0), ("start_seq", 0), ("seed", 0), ("writer", "python"),
                  ("virtual_device", None), ("boot_idle", False))


def run(args: argparse.Namespace) -> int:
    from poseaug_stream.stream.mock.device import MockDevice, MockDeviceConfig, write_stats
    from poseaug_stream.stream.mock.faults import FaultConfig
    from poseaug_stream.stream.mock.files import load_replay

    if args.qemu:
        return _run_qemu(args)
    if args.qemu_image is not None or args.icount is not None:
        raise InputError(None, "qemu", "--qemu-image and --icount go with --qemu")
    if args.replay is None:
        raise InputError(None, "replay", "pass --replay FILE (or --qemu for the emulated firmware)")
    imu = load_replay(args.replay)
    try:
        faults = FaultConfig(drop=args.drop, corrupt=args.corrupt, jitter_ms=args.jitter_ms,
                             disconnect_at_s=tuple(args.disconnect_at), disconnect_for_s=args.disconnect_for,
                             drop_commands=args.drop_commands, seed=args.seed)
    except ValueError as exc:
        raise InputError(None, "faults", str(exc)) from None
    if args.writer == "c":
        return _run_c(args, imu, faults)
    cfg = MockDeviceConfig(link=args.link, rate_hz=args.rate, speed=args.speed, loops=args.loops,
                           duration_s=args.seconds, start_seq=args.start_seq, status_every_s=args.status_every,
                           clock_drift_ppm=args.clock_drift_ppm, boot_idle=args.boot_idle, faults=faults)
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


def _run_qemu(args) -> int:
    """The firmware on QEMU until --seconds pass, QEMU exits, or Ctrl-C / SIGTERM."""
    import subprocess

    from poseaug_stream.stream.mock.qemu import MACHINE, QemuDevice
    from poseaug_stream.utils.atomic import atomic_write_json
    from poseaug_stream.utils.signals import handle_signals

    for name, default in _NOT_WITH_QEMU:
        if getattr(args, name) != default:
            flag = "--" + name.replace("_", "-")
            raise InputError(None, name, f"{flag} is not for --qemu (the firmware streams its own motion table "
                                         "from flash; the host sets its rate with cmd_set_rate)")
    dev = QemuDevice(image=args.qemu_image, link=args.link, drop_commands=args.drop_commands, icount_shift=args.icount)
    code = None
    with handle_signals():  # SIGTERM stops it as Ctrl-C does, under python -m too
        try:
            path = dev.start()
            boot = dev.log.wait_for(lambda ev: ev["event"] == "boot", 5.0) or {}
            print(f"mock device (firmware on QEMU {MACHINE}, Cortex-M3): {boot.get('table_samples', '?')} table samples "
                  f"of {boot.get('sensors', '?')} sensors, idle until cmd_start, on {dev.port} -> {path}",
                  file=sys.stderr, flush=True)
            code = dev.wait(args.seconds)
        except subprocess.TimeoutExpired:
            pass  # --seconds passed
        except KeyboardInterrupt:
            pass
        finally:
            dev.stop()
    counters = dev.log.counters()
    if args.stats_json:
        atomic_write_json(args.stats_json, {**counters, "sent": counters.get("imu_sent"), "writer": "qemu",
                                            "drop_commands": args.drop_commands, "exit_code": code})
    print(f"mock device (QEMU): sent {counters.get('imu_sent', 0)} IMU frames, {counters.get('frames_sent', 0)} frames "
          f"in all, {counters.get('tx_dropped', 0)} not sent (output buffer full), {counters.get('commands', 0)} commands "
          f"({counters.get('commands_dropped', 0)} lost by --drop-commands)", file=sys.stderr)
    if code is not None:  # QEMU ended by itself: a crash or a fault
        why = "; ".join(dev.log.other_lines) or f"exit code {code}"
        print(f"mock device (QEMU): the emulator stopped on its own: {why}", file=sys.stderr)
        return 1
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
