"""``poseaug vae train`` (stage 1 motion VAE) and ``poseaug augment`` (guided generation)."""

from __future__ import annotations

import argparse
from pathlib import Path

from poseaug_stream.utils.signals import stoppable

SPLITS = ("train", "val", "test")
SHARD_EXECUTORS = ("process", "ray")  # poseaug_stream.augment.scaleout.EXECUTORS (not imported: it loads torch)


def _positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def register(groups) -> None:
    g = groups.group("vae", "PoseAugment stage 1: the motion VAE")
    p = g.add_parser("train", help="train the motion VAE on a dataset's train split (validation on its val split)",
                     description="Train PoseAugment's motion VAE (stage 1) on DATA's train split, validated on its "
                     "val split, into --out: vae.pt, train_state.safetensors (for --resume), log.csv/log.json and "
                     "loss_curve.png, all written at the end of every epoch. Ctrl-C or SIGTERM stops it keeping the "
                     "last finished epoch (exit 130/143); --resume continues from there.")
    p.add_argument("--data", required=True, type=Path, help="dataset folder from 'poseaug dataset build'")
    p.add_argument("--out", required=True, type=Path,
                   help="run folder: vae.pt, train_state.safetensors, logs, loss curve")
    p.add_argument("--epochs", type=_positive_int, default=None, help="epochs (default 30; CPU-sized)")
    p.add_argument("--resume", action="store_true",
                   help="continue the run in --out from its last epoch, with its saved settings "
                        "(--epochs may raise the total)")
    p.add_argument("--seed", type=int, default=None,
                   help="seed of the initial weights and of every random draw (chunk cuts, sampling; default 0)")
    p.add_argument("--batch-size", type=_positive_int, default=None, help="chunks per batch (default 64)")
    p.add_argument("--chunk-len", type=_positive_int, default=None, help="frames per chunk L (default 30)")
    p.add_argument("--lr", type=float, default=None, help="peak learning rate (default 3e-4)")
    p.add_argument("--beta", type=float, default=None, help="KL weight (default 3e-3)")
    p.add_argument("--stop-after", type=_positive_int, default=None,
                   help="run at most this many epochs now (resume later with --resume)")
    p.add_argument("--threads", type=_positive_int, default=1,
                   help="torch CPU threads (default 1: on a busy machine 2 threads ran ~5x slower than 1)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(func=_train)

    p = groups.command("augment", "augment motion: the trained VAE (stage 1), then the physics QP (stage 2)")
    p.add_argument("--vae", required=True, type=Path, help="RUN_DIR/vae.pt from 'poseaug vae train'")
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--data", type=Path, help="dataset folder from 'poseaug dataset build'")
    src.add_argument("--input", type=Path, help="a single motion file (our .npz, AMASS, BVH, ...)")
    p.add_argument("--split", choices=SPLITS + ("all",), default="all",
                   help="dataset split to augment (default all; the output index keeps each clip's split)")
    p.add_argument("--times", type=_positive_int, default=4, help="augmented copies per clip")
    p.add_argument("--candidates", type=_positive_int, default=2, help="N of best-of-N sampling")
    p.add_argument("--window", type=_positive_int, default=200, help="frames per generation window")
    p.add_argument("--latent-scale", type=float, default=None,
                   help="posterior spread multiplier when sampling (1 = the paper; default: the value the model's "
                        "card chose on validation data when the file records one, else 1.5, see GenerationConfig)")
    p.add_argument("--select-on", choices=("frame", "rotations"), default="frame",
                   help="best-of-N criterion: MSE over the z-scored frame, or over the joint rotations only")
    p.add_argument("--seed", type=int, default=0,
                   help="seed of the latent samples (the same seed and settings give the same copies; default 0)")
    p.add_argument("--no-physics", action="store_true",
                   help="skip stage 2 (the physics QP that removes the VAE's jitter); kinematic copies only")
    from poseaug_stream.commands.physics import add_physics_options

    add_physics_options(p)
    p.add_argument("--executor", choices=("local",) + SHARD_EXECUTORS, default="local",
                   help="where the two stages run: 'local' (default) = stage 1 in this process, then stage 2 "
                        "through --physics-executor; 'process' / 'ray' = the clips in shards (the --max-rows "
                        "groups, so the copies do not depend on the number of workers), each worker running stage "
                        "1 and stage 2 on its shard (--physics-executor/--physics-workers unused)")
    p.add_argument("--workers", type=_positive_int, default=None,
                   help="workers of --executor process|ray (default: usable cores; with Ray: the CPUs of a local "
                        "instance it starts, and the actors it creates)")
    p.add_argument("-o", "--output", required=True, type=Path, help="folder for <clip>_aug<k>.npz (+ index)")
    p.add_argument("--report-json", type=Path, default=None, help="write metrics and speed here")
    p.add_argument("--max-rows", type=_positive_int, default=4096, help="decoder rows per vectorised pass")
    p.add_argument("--threads", type=_positive_int, default=1,
                   help="torch CPU threads (default 1: on a busy machine 2 threads ran ~5x slower than 1)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(func=_augment)

    plot = groups.group("plot", "plots (PNG)")
    p = plot.add_parser("augment", help="a clip and its augmented copies: stick figures and joint heights",
                        description="PNG of a source clip and its augmented copies: side-view stick figures at "
                        "five instants (original black, copies coloured) and the height (Y, m) of the left wrist, "
                        "right ankle and head over time (s).")
    p.add_argument("original", type=Path, help="source motion .npz")
    p.add_argument("copies", type=Path, nargs="+", help="augmented copies (<clip>_aug<k>.npz)")
    p.add_argument("-o", "--output", required=True, type=Path, help="PNG to write")
    p.set_defaults(func=_plot)


def _load_frames(files: list[Path], progress: bool):
    """Motion files -> (frames per clip, fps); every clip must share one frame rate."""
    from tqdm import tqdm

    from poseaug_stream.augment.representation import motion_to_frames
    from poseaug_stream.data.motion import load_motion
    from poseaug_stream.errors import InputError

    frames, fps = [], None
    for path in tqdm(files, desc="load", unit="clip", disable=not progress, leave=False):
        m = load_motion(path)
        if fps is None:
            fps = m.fps
        elif abs(m.fps - fps) > 1e-6:
            raise InputError(path, "fps", f"is {m.fps:g} Hz, other clips are {fps:g} Hz")
        frames.append(motion_to_frames(m).float())
    return frames, fps


def _dataset(path: Path):
    from poseaug_stream.data.dataset import load_dataset

    return load_dataset(path)


@stoppable("the last finished epoch is kept: continue with the same command and --resume")
def _train(args: argparse.Namespace) -> int:
    import torch

    from poseaug_stream.augment.train_vae import STATE_FILE, config_from_args, train_vae
    from poseaug_stream.errors import InputError

    torch.set_num_threads(args.threads)
    ds = _dataset(args.data)
    train_files, val_files = list(ds.files("train")), list(ds.files("val"))
    if not train_files:
        raise InputError(args.data, "train", "the dataset has no training clips")
    config = config_from_args(epochs=args.epochs, seed=args.seed, batch_size=args.batch_size,
                              chunk_len=args.chunk_len, lr=args.lr, beta=args.beta)
    if args.resume and not (args.out / STATE_FILE).is_file():
        raise InputError(args.out / STATE_FILE, None, "nothing to resume (no training state in --out)")
    train, fps = _load_frames(train_files, not args.no_progress)
    val, val_fps = _load_frames(val_files, not args.no_progress)
    if val and abs(val_fps - fps) > 1e-6:
        raise InputError(args.data, "val", f"clips are {val_fps:g} Hz, training clips {fps:g} Hz")
    result = train_vae(train, val, fps, args.out, config, resume=args.resume, progress=not args.no_progress,
                       data_info={"dataset": str(args.data)}, stop_after=args.stop_after,
                       resume_epochs=args.epochs if args.resume else None)
    last = result.history[-1] if result.history else {}
    val = last.get("val_recon")
    print(f"wrote {args.out / 'vae.pt'}: epoch {last.get('epoch')}, train recon {last['train_recon']:.4f}, "
          + ("no validation chunks (every val clip is shorter than a chunk)" if val is None else f"val recon {val:.4f}"))
    return 0


@stoppable("the copies written so far are kept: run the same command again to resume")
def _augment(args: argparse.Namespace) -> int:
    import torch

    from poseaug_stream.augment.files import SourceClip, augment_clips, write_augmented_index
    from poseaug_stream.augment.generate import GenerationConfig
    from poseaug_stream.augment.vae import load_vae
    from poseaug_stream.data.importers import import_motion
    from poseaug_stream.errors import InputError
    from poseaug_stream.utils.atomic import atomic_write_json

    torch.set_num_threads(args.threads)
    vae = load_vae(args.vae)
    try:
        latent_scale = args.latent_scale if args.latent_scale is not None else vae.recommended_latent_scale(1.5)
    except InputError as exc:
        raise InputError(args.vae, exc.field, exc.reason) from None
    config = GenerationConfig(times=args.times, candidates=args.candidates, window=args.window,
                              max_rows=max(args.max_rows, args.candidates), select_on=args.select_on,
                              latent_scale=latent_scale,
                              seed=args.seed)
    if args.input is not None:
        clips = [SourceClip(args.input)]
        read = lambda p: import_motion(p, fps=vae.fps)  # noqa: E731 - any format, resampled to the VAE's rate
        ds = None
    else:
        from poseaug_stream.data.motion import load_motion

        ds = _dataset(args.data)
        splits = SPLITS if args.split == "all" else (args.split,)
        clips = [SourceClip(Path(f), s) for s in splits for f in ds.files(s)]
        if not clips:
            raise InputError(args.data, args.split, "no clips in this split")
        read = load_motion
    sharded = args.executor != "local"
    physics = None
    if sharded and not args.no_physics:
        from poseaug_stream.commands.physics import _config  # what run_physics reads --physics-config with

        physics = _config(argparse.Namespace(config=args.physics_config, mass_kg=None, position_target=None,
                                             support=None))
    report = augment_clips(vae.model, vae.fps, clips, args.output, config, read=read, progress=not args.no_progress,
                           executor=args.executor, workers=args.workers, ray_address=args.ray_address,
                           physics=physics, keep_going=True)
    if report.failed and len(report.failed) == len(clips):
        clip, error = report.failed[0]
        raise InputError(clip, None, f"no clip could be augmented ({len(clips)} failed); first: {error}")
    settings = dict(times=config.times, candidates=config.candidates, window=config.window, seed=config.seed,
                    select_on=config.select_on, latent_scale=config.latent_scale,
                    physics=not args.no_physics, vae=str(args.vae), source=str(args.input or args.data),
                    split=None if args.input else args.split)
    if ds is not None:
        write_augmented_index(args.output, report.outputs, settings)
    out = report.as_dict()
    out.update(settings, threads=args.threads, executor=args.executor,
               workers=args.workers if sharded else None)
    if report.physics is not None:
        out["physics"] = report.physics.as_dict()
    elif not args.no_physics:
        from poseaug_stream.commands.physics import run_physics

        # Stage 2 optimises the written copies in place and skips copies that already carry its
        # outputs, so an interrupted run resumes per sequence. e_pos etc. above are stage 1's.
        out["physics"] = run_physics([p for o in report.outputs for p in o.paths], args, progress=not args.no_progress)
    if args.report_json is not None:
        atomic_write_json(args.report_json, out)
    print(_summary(report, config.times, args.output))
    return 0


def _summary(report, times: int, output: Path) -> str:
    """One line: what this run generated and how fast, and the metrics over every source."""
    new = report.sources - report.skipped
    metrics = (f"e_pos {report.metrics.e_pos_cm:.2f} cm, d_pos {report.metrics.d_pos_cm:.2f} cm, "
               f"e_rot {report.metrics.e_rot_deg:.2f} deg, d_rot {report.metrics.d_rot_deg:.2f} deg")
    if new == 0:
        return f"nothing to generate: all {report.skipped} sources were done before ({output}); {metrics}"
    new -= len(report.failed)
    done_before = f" ({report.skipped} sources done before)" if report.skipped else ""
    failed = f"; {len(report.failed)} sources FAILED (see the log and the report's errors)" if report.failed else ""
    if new <= 0:
        return f"nothing generated: {len(report.failed)} sources failed{done_before}; {metrics}"
    return (f"wrote {new * times} clips to {output}{done_before}: {metrics}, "
            f"{report.frames_per_s:.0f} frames/s{failed}")



def _plot(args: argparse.Namespace) -> int:
    from poseaug_stream.augment.plot import plot_copies
    from poseaug_stream.data.motion import load_motion

    plot_copies(load_motion(args.original), [load_motion(c) for c in args.copies], args.output)
    print(f"wrote {args.output}")
    return 0
