"""``poseaug imu synth`` (virtual IMUs from a motion file) and ``poseaug plot imu`` (PNG)."""

from __future__ import annotations

import argparse
from pathlib import Path

from poseaug_stream.commands import argtypes


_degrees = argtypes.number(0.0, 180.0, name="degrees")
_rate_hz = argtypes.number(0.0, 1000.0, lo_open=True, name="rate")

def register(groups) -> None:
    g = groups.group("imu", "virtual IMUs: synthesize orientations and accelerations from motion")
    p = g.add_parser("synth", help="six virtual IMUs (TransPose sites) from a motion .npz")
    p.add_argument("motion", type=Path, help="motion file written by 'poseaug motion ...'")
    p.add_argument("-o", "--output", required=True, type=Path, help="IMU .npz to write")
    p.add_argument("--noise", choices=("none", "realistic"), default="none",
                   help="sensor noise preset (realistic = Bosch BMI160 data sheet values)")
    p.add_argument("--frame", choices=("global", "sensor"), default="global",
                   help="global: free acceleration, global frame (TransPose); sensor: specific force incl. gravity")
    p.add_argument("--seed", type=argtypes.non_negative_int, default=0, help="noise seed")
    p.add_argument("--smooth-n", type=int, default=4, help="acceleration smoothing span in frames at 60 Hz")
    p.add_argument("--ends", choices=("zero", "reflect"), default="zero", help="acceleration of the end frames")
    p.add_argument("--calibration-lead", action=argparse.BooleanOptionalAction, default=None,
                   help="prepend what 'poseaug stream --calibrate' asks for (stand still holding sensor 1 on the "
                        "body axes, T-pose, then into the clip: 17.5 s, marked in the file so evaluation skips it); "
                        "default on with --frame sensor, off with --frame global")
    p.add_argument("--mounting-deg", type=_degrees, default=0.0, metavar="DEG",
                   help="strap the sensors on turned by up to DEG degrees about random axes (seeded by --seed; "
                        "stored in the file as the truth a calibration should recover); default 0: on the bones")
    p.set_defaults(func=_synth)

    p = g.add_parser("import-dot", help="Movella DOT CSV exports (one per sensor) -> IMU .npz",
                     description="Import the CSV files the Movella DOT app exports (PacketCounter, SampleTimeFine, "
                                 "Quat_W..Z, FreeAcc_X..Z; ENU earth frame) as one IMU sequence, Y up, aligned on "
                                 "SampleTimeFine and resampled over the time every sensor covers.")
    p.add_argument("--sensor", action="append", required=True, metavar="SITE=FILE",
                   help="a site (left_forearm, right_forearm, left_lower_leg, right_lower_leg, head, pelvis) and its "
                        "CSV; repeat for each sensor")
    p.add_argument("-o", "--output", required=True, type=Path, help="IMU .npz to write")
    p.add_argument("--fps", type=_rate_hz, default=None, metavar="HZ",
                   help="output rate (default: the files' OutputRate, else their measured rate)")
    p.add_argument("--align", choices=("time", "start"), default="time",
                   help="time: on SampleTimeFine (sensors synchronised in the DOT app); start: first samples together")
    p.add_argument("--max-gap", type=argtypes.positive, default=1.0, metavar="S",
                   help="longest run of dropped packets to interpolate over, in seconds (default 1)")
    p.set_defaults(func=_import_dot)

    plot = groups.group("plot", "plots (PNG)")
    p = plot.add_parser("imu", help="per-site accelerations, orientations and gyro over time")
    p.add_argument("imu", type=Path, help="IMU file written by 'poseaug imu synth'")
    p.add_argument("-o", "--output", required=True, type=Path, help="PNG to write")
    p.set_defaults(func=_plot)


def _synth(args: argparse.Namespace) -> int:
    from poseaug_stream.data.motion import load_motion
    from poseaug_stream.imu.noise import add_imu_noise
    from poseaug_stream.data.imu_sequence import save_imu
    from poseaug_stream.imu.synth import synthesize_imu

    from poseaug_stream.imu.calibration_lead import LeadConfig, random_mounting, synthesize_with_calibration_lead

    motion = load_motion(args.motion)
    mounting = random_mounting(args.mounting_deg, seed=args.seed) if args.mounting_deg > 0 else None
    lead = args.calibration_lead if args.calibration_lead is not None else args.frame == "sensor"
    if lead:
        imu = synthesize_with_calibration_lead(motion, frame=args.frame, mounting=mounting,
                                               config=LeadConfig(seed=args.seed), smooth_n=args.smooth_n,
                                               ends=args.ends)
    else:
        imu = synthesize_imu(motion, frame=args.frame, mounting=mounting, smooth_n=args.smooth_n, ends=args.ends)
    if args.noise != "none":
        imu = add_imu_noise(imu, args.noise, seed=args.seed)
    save_imu(args.output, imu)
    print(f"wrote {args.output}: {imu.num_sensors} sensors, {imu.num_frames} frames at {imu.fps:g} Hz, "
          f"frame={imu.frame}, noise={args.noise}")
    if lead:
        print(f"calibration lead: frames 0-{imu.motion_start - 1} ({imu.motion_start / imu.fps:.1f} s: stand holding "
              f"sensor 1 on the body axes, T-pose, into the clip); the clip starts at frame {imu.motion_start}")
    return 0


def _import_dot(args: argparse.Namespace) -> int:
    from poseaug_stream.errors import InputError
    from poseaug_stream.imu.movella_dot import dot_to_imu, read_dot_csv
    from poseaug_stream.data.imu_sequence import save_imu

    recordings = {}
    for item in args.sensor:
        site, sep, file = item.partition("=")
        if not sep or not site or not file:
            raise InputError(None, "sensor", f"expected SITE=FILE, got {item!r}")
        if site in recordings:
            raise InputError(None, "sensor", f"{site} given twice")
        recordings[site] = read_dot_csv(file)
    imu = dot_to_imu(recordings, fps=args.fps, align=args.align, max_gap_s=args.max_gap, name=args.output.stem)
    save_imu(args.output, imu)
    for site in imu.sites:
        r = recordings[site]
        print(f"  {site}: {r.path} (tag {r.tag or '-'}): {len(r.packet)} samples, {r.dropped} dropped packets "
              f"interpolated, {(r.time_us[-1] - r.time_us[0]) * 1e-6:.2f} s")
    print(f"wrote {args.output}: {imu.num_sensors} sensors, {imu.num_frames} frames at {imu.fps:g} Hz "
          f"({imu.duration_s:.2f} s all sensors cover), frame=global (Y up: x East, y up, z South)")
    return 0


def _plot(args: argparse.Namespace) -> int:
    from poseaug_stream.imu.plot import plot_imu
    from poseaug_stream.data.imu_sequence import load_imu

    plot_imu(load_imu(args.imu), args.output)
    print(f"wrote {args.output}")
    return 0
