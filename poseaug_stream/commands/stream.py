"""``poseaug stream`` (live capture) and ``poseaug mock-device`` (a fake serial device on a pty).

A thin layer: arguments -> a source, an estimator, a calibration, sinks -> :class:`Pipeline`.
"""

from __future__ import annotations

import argparse
import logging
import sys
import threading
from pathlib import Path

from poseaug_stream.commands import argtypes
from poseaug_stream.errors import InputError
from poseaug_stream.stream.protocol_table import POSEAUG, PROTOCOL_TABLE, describe
from poseaug_stream.utils.input_files import check_input_file

log = logging.getLogger(__name__)


#: frames per model call of a replay at --speed 0 (the chunk model's per-frame cost levels off
#: by ~256 frames: 0.35 ms at 256 against 0.40 at 64 and 1.5 at 1, one thread, this machine)
OFFLINE_MODEL_BATCH = 256


def register(groups) -> None:
    p = groups.command("stream", "live capture: serial/HID/replay -> calibration -> ONNX TransPose -> sinks")
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--serial", action="append", metavar="PORT",
                     help="serial port or pyserial URL; repeat to merge single-sensor devices (one per site)")
    src.add_argument("--hid", metavar="VID:PID", help="USB HID device, hex ids (e.g. 1209:0001)")
    src.add_argument("--replay", type=Path, metavar="FILE", help="play a raw capture or IMU file in-process")
    p.add_argument("--protocol", default=POSEAUG.cli_name, choices=[d.cli_name for d in PROTOCOL_TABLE.values()],
                   help="byte protocol on the serial port(s)")
    p.add_argument("--baud", type=argtypes.positive_int, default=POSEAUG.baud, metavar="BIT_S",
                   help=f"serial line speed in bit/s (default {POSEAUG.baud}; ptys ignore it)")
    p.add_argument("--sites", default=None, help="comma-separated sites of the ports (single-sensor protocols)")
    p.add_argument("--speed", type=argtypes.non_negative, default=1.0,
                   help="--replay speed factor (1 = real time, 0 = as fast as possible)")
    p.add_argument("--model", default=None,
                   help="ONNX model (default models/transpose_online_captured.onnx, trained on captured "
                        "Bandai Namco motion: CC BY-NC 4.0, non-commercial use; models/transpose_online.onnx is "
                        "trained on generated motion only, no data licence); 'none': raw sensor bones on the "
                        "skeleton; 'off': no poses (IMU only, any number of sensors)")
    cal = p.add_mutually_exclusive_group()
    cal.add_argument("--calibration", type=Path, default=None, help="use this calibration file")
    cal.add_argument("--calibrate", nargs="?", const=Path("calibration.json"), type=Path, metavar="OUT",
                     help="run the guided calibration first and save it (default calibration.json)")
    p.add_argument("--record", type=Path, default=None,
                   help="record to this .npz, kept up to date about every second (raw bytes beside it, .raw)")
    p.add_argument("--bvh", type=Path, default=None, help="with --record: also export the poses as BVH at the end")
    p.add_argument("--seconds", type=argtypes.positive, default=None, metavar="S",
                   help="stop after S seconds of wall time")
    p.add_argument("--stats-json", type=Path, default=None, help="write the run's counters here")
    p.add_argument("--vmc", nargs="?", const="127.0.0.1:39539", default=None, metavar="HOST:PORT",
                   help="send VMC protocol (OSC/UDP), default 127.0.0.1:39539")
    p.add_argument("--lsl", action="store_true", help="publish an LSL outlet (pylsl)")
    p.add_argument("--view", nargs="?", const="native", default=None, choices=("native", "web"),
                   help="live 3D view (rerun): 'native' (default) opens the viewer's window (needs a display); "
                        "'web' serves the web viewer over HTTP on port 9090 for a browser")
    p.add_argument("--rrd", type=Path, default=None, metavar="FILE",
                   help="save the 3D view as a rerun recording (.rrd) to open later with 'rerun FILE' (no display "
                        "needed)")
    p.add_argument("--view-port", type=argtypes.port, default=9876, metavar="PORT",
                   help="TCP port of the viewer's gRPC server (default 9876)")
    p.add_argument("--bind", type=argtypes.bind_address, default="127.0.0.1", metavar="ADDRESS",
                   help="address the servers this command starts (the rerun viewer) listen on: default 127.0.0.1, "
                        "this machine only; 0.0.0.0 opens them to the network")
    p.add_argument("--gap", choices=("interpolate", "hold"), default="interpolate", help="how to fill dropped frames")
    p.add_argument("--wait", type=argtypes.non_negative, default=5.0, metavar="S",
                   help="seconds to wait for a serial port or HID device to appear at start (0 = fail at once)")
    p.add_argument("--idle-exit", type=argtypes.positive, default=None, metavar="S",
                   help="stop after S seconds without frames")
    p.add_argument("--quiet", action="store_true", help="no status line")
    p.add_argument("--realtime", action="store_true",
                   help="run the capture loop with real-time scheduling (SCHED_FIFO; needs the privilege)")
    p.set_defaults(func=_stream)

    p = groups.command("mock-device", "play an IMU file through the wire protocol on a pty, with fault injection")
    from poseaug_stream.stream.mock.cli import add_arguments

    add_arguments(p)
    p.set_defaults(func=_mock_device)


def _mock_device(args: argparse.Namespace) -> int:
    from poseaug_stream.stream.mock.cli import run

    return run(args)


def build_source(args: argparse.Namespace):
    """The source the arguments name."""
    from poseaug_stream.stream.protocol.messages import SENSOR_SITES
    from poseaug_stream.stream.sources import (HidSource, HidSourceConfig, MergedSource, ReconnectPolicy,
                                               SerialSource, SerialSourceConfig)
    from poseaug_stream.stream.sources.hid.source import parse_vid_pid

    policy = ReconnectPolicy(connect_timeout_s=max(0.0, args.wait))
    protocol = describe(args.protocol)
    if args.replay is not None:
        return _replay_source(args.replay, args.speed)
    if args.hid is not None:
        vid, pid = parse_vid_pid(args.hid)
        return HidSource(HidSourceConfig(vid, pid, reconnect=policy))
    ports = args.serial
    sites = tuple(s for s in (args.sites or "").split(",") if s) or SENSOR_SITES[:len(ports)]
    if len(ports) == 1 and not protocol.single_sensor:
        return SerialSource(SerialSourceConfig(ports[0], baudrate=args.baud, protocol=protocol.name, reconnect=policy))
    if len(sites) != len(ports):
        raise InputError(None, "sites", f"{len(ports)} ports need {len(ports)} sites, got {list(sites)}")
    if not protocol.single_sensor:
        singles = " or ".join(d.cli_name for d in PROTOCOL_TABLE.values() if d.single_sensor)
        raise InputError(None, "serial", f"several ports merge single-sensor devices: pass --protocol {singles}")
    srcs = [SerialSource(SerialSourceConfig(port, baudrate=args.baud, protocol=protocol.name, site=site,
                                            reconnect=policy, rate_hz=protocol.rate_hz))
            for port, site in zip(ports, sites)]
    return srcs[0] if len(srcs) == 1 else MergedSource(srcs)


def _replay_source(path: Path, speed: float):
    from poseaug_stream.stream.mock.files import load_replay
    from poseaug_stream.stream.sources import ReplaySource

    check_input_file(path)
    # at full speed one read hands the pipeline a model chunk's worth of frames (OFFLINE_MODEL_BATCH)
    kw = {"batch": OFFLINE_MODEL_BATCH} if speed == 0 else {}
    if path.suffix in (".raw", ".bin"):
        return ReplaySource.from_file(path, speed=speed, **kw)
    return ReplaySource.from_imu(load_replay(path), speed=speed, **kw)


def build_sinks(args: argparse.Namespace, extra_status=None) -> list:
    from poseaug_stream.stream.sinks import LslSink, Recorder, RerunSink, StatusLine, VmcSink
    from poseaug_stream.stream.sinks.vmc import parse_host_port

    sinks = []
    if args.view or args.rrd is not None:
        # first: a viewer that fails to start then fails before any file is created
        sinks.append(RerunSink(view=args.view, save_path=args.rrd, bind=args.bind, port=args.view_port))
    if args.record is not None:
        sinks.append(Recorder(args.record))
    if args.vmc is not None:
        host, port = parse_host_port(args.vmc)
        sinks.append(VmcSink(host, port))
    if args.lsl:
        sinks.append(LslSink())
    if not args.quiet:
        sinks.append(StatusLine(extra=extra_status))
    return sinks


def check_devices(args: argparse.Namespace) -> None:
    """Fail (or wait, see ``--wait``) before the model loads when the device is not there or not
    ours to open: a typo in a port name costs milliseconds, not a model load."""
    from poseaug_stream.stream.sources.hid.probe import check_hid_device
    from poseaug_stream.stream.sources.hid.source import parse_vid_pid
    from poseaug_stream.stream.sources.serial.probe import check_serial_port

    def say(text: str) -> None:
        print(f"stream: {text}", file=sys.stderr, flush=True)

    if args.hid is not None:
        check_hid_device(*parse_vid_pid(args.hid), wait_s=args.wait, on_wait=say)
    for port in args.serial or ():
        check_serial_port(port, wait_s=args.wait, on_wait=say)


def _keyboard(pipeline) -> None:
    """'h' + Enter: heading reset; 'q' + Enter: stop (only when stdin is a terminal)."""
    for line in sys.stdin:
        cmd = line.strip().lower()
        if cmd == "h":
            pipeline.request_heading_reset()
            print("heading reset", file=sys.stderr)
        elif cmd == "q":
            pipeline.stop()
            return


# What the reference build and the adapters' sensors send at (docs/hardware.md).
_DEVICE_BAUDS = ", ".join(d.baud_note for d in PROTOCOL_TABLE.values())


def _diagnosis(stats: dict, pipeline, args: argparse.Namespace) -> list[str]:
    """End-of-run lines saying what the counters mean when something was wrong with the sensors
    or the line (the troubleshooting of docs/hardware.md quotes them)."""
    lines = []
    summary = pipeline.sensor_flags.summary()
    if summary:
        lines.append(summary)
    src = stats["source"]
    bad = sum(int(src.get(k) or 0) for k in ("crc_errors", "cobs_errors", "length_errors", "version_errors"))
    # bytes came but not one frame of any type decoded: the line speaks another speed or protocol
    if stats["frames"] == 0 and src.get("bytes_in") and not stats["other_frames"]:
        undecodable = f" ({bad} undecodable)" if bad else ""
        lines.append(f"{src['bytes_in']} bytes received, no valid frame{undecodable}: not --protocol "
                     f"{args.protocol} at --baud {args.baud}? Devices send at {_DEVICE_BAUDS}")
    return lines


def _stream(args: argparse.Namespace) -> int:
    from poseaug_stream.stream.calibration import (CalibrationError, CalibrationFlow, load_calibration,
                                                   save_calibration)
    from poseaug_stream.stream.inference import load_estimator
    from poseaug_stream.stream.pipeline import Pipeline, PipelineConfig
    from poseaug_stream.stream.sinks.recorder import export_bvh, raw_path
    from poseaug_stream.stream.sources.commands import CommandTimeout
    from poseaug_stream.utils.atomic import atomic_write_json

    if args.bvh is not None and args.record is None:
        raise InputError(None, "bvh", "--bvh exports the recording: pass --record too")
    source = build_source(args)
    check_devices(args)
    sinks = build_sinks(args)
    for sink in sinks:
        sink.check()  # e.g. --view without a display: said now, not after the model load
    estimator = load_estimator(args.model)
    calibration = load_calibration(args.calibration) if args.calibration else None
    flow = None
    if args.calibrate is not None:
        flow = CalibrationFlow(sites=source.info.sites, on_prompt=lambda text: print(text, file=sys.stderr, flush=True))

    def calibrated(cal):
        save_calibration(args.calibrate, cal)
        print(f"calibration saved to {args.calibrate}", file=sys.stderr)

    offline = args.replay is not None and args.speed == 0  # nobody waits for a frame: chunk the model
    config = PipelineConfig(gap_policy=args.gap, realtime=args.realtime,
                            model_batch=OFFLINE_MODEL_BATCH if offline else 1)
    pipeline = Pipeline(source, estimator, calibration=calibration, flow=flow, sinks=sinks, config=config,
                        on_calibrated=calibrated if flow else None)
    if sys.stdin is not None and sys.stdin.isatty():
        threading.Thread(target=_keyboard, args=(pipeline,), daemon=True).start()
        print("stream: 'h' + Enter resets the heading, 'q' + Enter stops", file=sys.stderr)
    failed = None
    try:
        pipeline.run(seconds=args.seconds, idle_timeout_s=args.idle_exit)
    except KeyboardInterrupt:
        pass
    except (CalibrationError, CommandTimeout) as exc:  # the run's files, counters and diagnosis still follow
        failed = exc
    if flow is not None and not flow.done and failed is None:
        failed = flow.incomplete_error()  # the samples ended first: that is a failure too, not exit 0
    stats = pipeline.stats_json()
    if args.stats_json is not None:
        atomic_write_json(args.stats_json, stats)
    if args.bvh is not None and failed is None:  # no poses without a calibration
        export_bvh(args.record, args.bvh)
        print(f"wrote {args.bvh}", file=sys.stderr)
    print(f"stream: {stats['frames']} frames, {stats['dropped']} dropped, {stats['crc_errors']} CRC errors, "
          f"{stats['reconnects']} reconnects, latency p50 {stats['latency_p50_ms']} ms "
          f"p99 {stats['latency_p99_ms']} ms", file=sys.stderr)
    for line in _diagnosis(stats, pipeline, args):
        print(f"stream: {line}", file=sys.stderr)
    if isinstance(failed, CommandTimeout):  # the device never started: the lines above say what came instead
        raise failed
    if failed is not None:
        kept = f" (the raw frames are saved in {raw_path(args.record)})" if args.record is not None else ""
        raise CalibrationError(f"{failed}{kept}")
    return 0
