"""``poseaug motion ...``: generate, inspect and import motion."""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def register(groups) -> None:
    g = groups.group("motion", "generate, inspect, import and export motion sequences")

    p = g.add_parser("generate", help="procedural SMPL-24 motion (no dataset needed)")
    p.add_argument("--kind", required=True, help="motion kind, see 'poseaug motion kinds'")
    p.add_argument("--seconds", type=float, default=10.0, help="duration in seconds")
    p.add_argument("--seed", type=int, default=0, help="random seed: the same seed gives the same motion (default 0)")
    p.add_argument("--speed", type=float, default=1.0, help="tempo multiplier (1 = typical adult)")
    p.add_argument("--stride", type=float, default=None, help="stride length in metres (locomotion kinds)")
    p.add_argument("--height", type=float, default=None, help="body height in metres (default SMPL mean 1.70)")
    p.add_argument("--fps", type=float, default=60.0, help="frame rate in Hz (default 60)")
    p.add_argument("-o", "--output", required=True, type=Path, help="motion file to write (.npz)")
    p.set_defaults(func=_generate)

    p = g.add_parser("kinds", help="list the generated motion kinds")
    p.set_defaults(func=_kinds)

    p = g.add_parser("info", help="frames, fps, duration, joints and source of a motion file")
    p.add_argument("file", type=Path, help="motion file written by poseaug (.npz; import other formats first)")
    p.add_argument("--json", action="store_true", help="print JSON instead of text")
    p.set_defaults(func=_info)

    p = g.add_parser("import", help="import AMASS .npz, DIP-IMU .pkl or BVH into our motion format",
                     description="Import a motion file. BVH files are retargeted onto the SMPL-24 body "
                     "(built-in mappings: CMU cgspeed, Bandai Namco, SMPL; name heuristics for Mixamo-style "
                     "rigs; --mapping for anything else).")
    p.add_argument("file", type=Path, help="AMASS .npz, DIP-IMU .pkl or .bvh file to import")
    p.add_argument("-o", "--output", required=True, type=Path, help="motion file to write (.npz)")
    p.add_argument("--fps", type=float, default=60.0, help="output frame rate in Hz, resampled (default 60)")
    b = p.add_argument_group("BVH options")
    b.add_argument("--mapping", type=Path, default=None,
                   help="joint mapping file (TOML or JSON: SMPL joint name -> source joint; example in "
                   "poseaug_stream/data/bvh/mappings/example_mapping.toml); default: detect")
    b.add_argument("--unit", choices=("m", "cm", "mm", "in", "ft", "cmu"), default=None,
                   help="length unit of the file (default: detected from the leg length)")
    b.add_argument("--height", default=None, help="SMPL body height in metres, or 'source' for the "
                   "performer's (needs the right unit); default: SMPL mean shape")
    b.add_argument("--floor", choices=("auto", "source"), default=None,
                   help="'auto': lowest soles on y = 0; 'source': keep the file's y = 0 (default: per mapping)")
    b.add_argument("--report-json", type=Path, default=None,
                   help="write a quality report (JSON): bone-direction error per SMPL joint in degrees, split "
                   "into rig geometry (structural_deg) and tracking, joint offsets from the source in cm, foot "
                   "slip in cm/s, frames, fps (keys mean_bone_dir_err_deg, max_bone_dir_err_deg, "
                   "max_structural_err_deg, max_tracking_err_deg, mean_joint_offset_cm, per_joint, ...)")
    p.set_defaults(func=_import)


def _generate(args: argparse.Namespace) -> int:
    from poseaug_stream.data.procedural import generate_motion
    from poseaug_stream.data.motion import save_motion

    motion = generate_motion(args.kind, seconds=args.seconds, seed=args.seed, speed=args.speed,
                             stride_m=args.stride, height_m=args.height, fps=args.fps)
    save_motion(args.output, motion)
    print(f"wrote {args.output}: {motion.name}, {motion.num_frames} frames at {motion.fps:g} Hz")
    return 0


def _kinds(args: argparse.Namespace) -> int:
    from poseaug_stream.data.procedural import GENERATED_KINDS

    print("\n".join(GENERATED_KINDS))
    return 0


def motion_info(path: Path) -> dict:
    """Summary of a motion file as a JSON-able dict."""
    from poseaug_stream.data.motion import load_motion

    m = load_motion(path)
    return {"file": str(path), "name": m.name, "source": m.source, "frames": m.num_frames, "fps": m.fps,
            "duration_s": round(m.duration_s, 6), "joints": 24, "gender": m.gender,
            "extras": sorted(m.extras)}


def _info(args: argparse.Namespace) -> int:
    info = motion_info(args.file)
    if args.json:
        print(json.dumps(info))
    else:
        for k, v in info.items():
            print(f"{k:>10}: {v}")
    return 0


def _height(value: str | None) -> float | str | None:
    from poseaug_stream.errors import InputError

    if value is None or value == "source":
        return value
    try:
        return float(value)
    except ValueError:
        raise InputError(None, "--height", f"must be metres or 'source', got {value!r}") from None


def _import(args: argparse.Namespace) -> int:
    from poseaug_stream.data.importers import import_motion
    from poseaug_stream.data.motion import save_motion
    from poseaug_stream.errors import InputError
    from poseaug_stream.utils.atomic import atomic_write_json

    bvh_opts = {"mapping": args.mapping, "unit": args.unit, "height_m": _height(args.height), "floor": args.floor}
    if args.file.suffix.lower() == ".bvh":
        from poseaug_stream.data.bvh import import_bvh
        from poseaug_stream.data.bvh.quality import describe_bone_errors

        result = import_bvh(args.file, fps=args.fps, **bvh_opts)
        motion = result.motion
        if args.report_json is not None:
            atomic_write_json(args.report_json, result.report)
        rep = result.report
        summary = f" (mapping {rep['mapping']}; {describe_bone_errors(rep)})"
    else:
        given = [f"--{k.replace('_m', '').replace('_', '-')}" for k, v in bvh_opts.items() if v is not None]
        if args.report_json is not None:
            given.append("--report-json")
        if given:
            raise InputError(args.file, None, f"{', '.join(given)} only apply to BVH files")
        motion = import_motion(args.file, fps=args.fps)
        summary = ""
    save_motion(args.output, motion)
    print(f"wrote {args.output}: {motion.num_frames} frames at {motion.fps:g} Hz from {args.file}{summary}")
    return 0
