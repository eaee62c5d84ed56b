"""``poseaug motion export`` (SMPL motion -> BVH) and ``poseaug plot motion`` (skeleton PNG)."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(groups) -> None:
    g = groups.group("motion", "generate, inspect, import and export motion sequences")
    p = g.add_parser("export", help="write a motion as BVH (SMPL skeleton) for Blender/MotionBuilder",
                     description="Write any motion file (ours, AMASS, DIP, BVH) as a BVH of the SMPL-24 "
                     "skeleton: T-pose rest facing +Z, Y up, floor at y = 0, ZXY Euler channels.")
    p.add_argument("file", type=Path, help="motion file: ours (.npz), AMASS .npz, DIP-IMU .pkl or BVH")
    p.add_argument("-o", "--output", required=True, type=Path, help="BVH file to write")
    p.add_argument("--unit", choices=("cm", "m", "mm"), default="cm", help="length unit of the BVH (default cm)")
    p.set_defaults(func=_export)

    plot = groups.group("plot", "plots (PNG)")
    p = plot.add_parser("motion", help="skeleton of a motion at a few frames; BVH: over the source skeleton",
                        description="Front and side views of the SMPL skeleton at a few frames, in metres, "
                        "Y up, the floor at y = 0. For a BVH file the clip is retargeted and drawn over the source "
                        "skeleton (grey), which shows retargeting errors at a glance: bone directions are "
                        "matched, bone lengths stay SMPL's. A motion whose translation starts at 0 (a model's "
                        "output) is drawn standing on the floor.")
    p.add_argument("file", type=Path, help="a BVH file or any motion file")
    p.add_argument("-o", "--output", required=True, type=Path, help="PNG to write")
    p.add_argument("--frames", type=int, nargs="+", default=None,
                   help="frame indices, 0-based at the file's own frame rate (default: --count spread over the clip)")
    p.add_argument("--count", type=int, default=4, help="number of frames drawn when --frames is not given (default 4)")
    p.add_argument("--mapping", type=Path, default=None, help="BVH joint mapping file (TOML/JSON); default: detect")
    p.add_argument("--unit", choices=("m", "cm", "mm", "in", "ft", "cmu"), default=None,
                   help="BVH length unit (default: detected from the leg length)")
    p.set_defaults(func=_plot)


def _export(args: argparse.Namespace) -> int:
    from poseaug_stream.data.bvh import write_bvh
    from poseaug_stream.data.importers import import_motion

    motion = import_motion(args.file, fps=None)
    write_bvh(args.output, motion, unit=args.unit)
    print(f"wrote {args.output}: {motion.num_frames} frames at {motion.fps:g} Hz, SMPL skeleton in {args.unit}")
    return 0


def _plot(args: argparse.Namespace) -> int:
    from poseaug_stream.data.plot_motion import choose_frames, plot_motion

    if args.file.suffix.lower() == ".bvh":
        from poseaug_stream.data.bvh import import_bvh
        from poseaug_stream.data.bvh.quality import describe_bone_errors

        result = import_bvh(args.file, fps=None, mapping=args.mapping, unit=args.unit)
        res, motion = result.retarget, result.motion
        frames = args.frames or choose_frames(motion.num_frames, args.count)
        rep = result.report
        errors = describe_bone_errors(rep, sep="\n")
        title = (f"{motion.name} ({rep['mapping']}, {rep['source_fps']:g} fps): SMPL (left blue, right red) over "
                 f"the source (grey; green rings = mapped points)\n{errors}")
        plot_motion(motion, args.output, frames, res.source_joints, res.source_parents, res.source_points, title=title)
    else:
        from poseaug_stream.data.importers import import_motion
        from poseaug_stream.errors import InputError

        if args.mapping is not None or args.unit is not None:
            raise InputError(args.file, None, "--mapping and --unit only apply to BVH files")
        motion = import_motion(args.file, fps=None)
        plot_motion(motion, args.output, args.frames or choose_frames(motion.num_frames, args.count))
    print(f"wrote {args.output}")
    return 0
