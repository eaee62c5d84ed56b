"""``poseaug transpose train|eval|export-onnx|quantize``, ``poseaug bench onnx`` and ``poseaug dataset generate``."""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path

from poseaug_stream.commands import argtypes

log = logging.getLogger(__name__)


def _positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def _non_negative_float(text: str) -> float:
    value = float(text)
    if not value >= 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text}")
    return value


def register(groups) -> None:
    g = groups.group("transpose", "TransPose: train on synthetic IMU, evaluate, export the streaming model to ONNX")
    p = g.add_parser("train", help="train TransPose on a dataset's train split (val split each epoch)",
                     description="Train the five TransPose stages on virtual IMUs synthesised from DATASET_DIR "
                     "(any dataset folder: generated, BVH, AMASS, augmented). Writes RUN_DIR/model.pt (best val "
                     "epoch), train_state.safetensors (for --resume), logs and learning_curve.png. Data-parallel: "
                     "torchrun --nproc-per-node N -m poseaug_stream.cli transpose train ...")
    p.add_argument("--data", type=Path, metavar="DATASET_DIR",
                   help="dataset folder ('poseaug dataset build|generate'): its train and val splits are used "
                   "(with --resume, default: the run's own)")
    p.add_argument("--out", required=True, type=Path, metavar="RUN_DIR", help="run folder to write (or --resume)")
    p.add_argument("--variant", choices=("online", "offline"), default=None, help="default online (zero look-ahead)")
    p.add_argument("--imu-noise", choices=("none", "realistic"), default=None,
                   help="sensor noise model on the synthetic IMU (default none)")
    p.add_argument("--jitter", type=_non_negative_float, default=None, metavar="SIGMA",
                   help="IMU-space Jitter baseline: Gaussian noise of SIGMA on the 72 network inputs (default off)")
    p.add_argument("--epochs", type=_positive_int, default=None, help="epochs (default 30)")
    p.add_argument("--resume", action="store_true", help="continue RUN_DIR with its saved settings (--epochs may raise the total)")
    p.add_argument("--batch-size", type=_positive_int, default=None, help="windows per update (default 32)")
    p.add_argument("--window", type=_positive_int, default=None, help="frames per window (default 200)")
    p.add_argument("--lr", type=float, default=None, help="Adam learning rate (default 1e-3)")
    p.add_argument("--hidden", type=_positive_int, nargs=5, default=None, metavar="H",
                   help="hidden sizes of pose_s1 pose_s2 pose_s3 tran_b1 tran_b2 (default 256 64 128 64 256)")
    p.add_argument("--seed", type=int, default=None, help="seed of every random draw (default 0)")
    p.add_argument("--max-minutes", type=float, default=None, help="stop after the epoch that reaches this wall time")
    p.add_argument("--max-cpu-minutes", type=float, default=None,
                   help="stop after the epoch that reaches this CPU time (all threads of the process)")
    p.add_argument("--threads", type=_positive_int, default=None, help="torch threads per process (default 2)")
    p.add_argument("--device", choices=("cpu", "cuda"), default=None, help="torch device (default cpu)")
    p.add_argument("--cache-dir", type=Path, default=None, help="IMU/target cache (default RUN_DIR/cache)")
    p.add_argument("--no-cache", action="store_true", help="synthesise the IMU in memory only")
    p.add_argument("--no-progress", action="store_true", help="no progress bar (log lines per epoch only)")
    p.set_defaults(func=_train)

    p = g.add_parser("eval", help="metrics on the DIP-IMU test split or a dataset split with synthetic IMU",
                     description="Score a TransPose model on the DIP-IMU test split (real sensors) or on a split of "
                     "DATASET_DIR with synthetic IMU. With --data the synthetic IMU gets the noise the model was "
                     "trained with (read from the model file), so the scores are for the inputs it was made for; "
                     "--imu-noise none|realistic chooses another. The summary and the JSON name the noise used.")
    model = p.add_mutually_exclusive_group(required=True)
    model.add_argument("--ckpt", type=Path, help="RUN_DIR/model.pt (torch; the whole sequence at once)")
    model.add_argument("--model", type=Path, metavar="MODEL.onnx",
                       help="an exported online model (e.g. models/transpose_online.onnx), stepped frame by frame "
                            "from a zero state per sequence, as 'poseaug stream' runs it")
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--dip", type=Path, metavar="DIP_DIR", help="DIP-IMU folder (subjects s_09, s_10 are the test split)")
    src.add_argument("--data", type=Path, metavar="DATASET_DIR", help="dataset folder (synthetic IMU)")
    p.add_argument("--split", choices=("train", "val", "test"), default="test", help="with --data (default test)")
    p.add_argument("--imu-noise", choices=("training", "none", "realistic"), default="training",
                   help="sensor noise on the synthetic IMU with --data (default: the noise the model was trained "
                   "with, from its metadata; none when the file does not record it)")
    p.add_argument("--seed", type=int, default=0, help="noise seed with --data (default 0)")
    p.add_argument("--smpl", type=Path, default=None, help="a real SMPL model file: enables the mesh error")
    p.add_argument("--json", action="store_true", help="print JSON (metrics, per-sequence rows)")
    p.add_argument("-o", "--output", type=Path, default=None, help="also write the JSON here")
    p.add_argument("--threads", type=_positive_int, default=2, help="torch threads (default 2)")
    p.add_argument("--progress", action="store_true", help="show a progress bar over the sequences")
    p.set_defaults(func=_eval)

    p = g.add_parser("export-onnx", help="export the online model as a per-frame ONNX graph (state as inputs/outputs)")
    p.add_argument("--ckpt", required=True, type=Path, help="RUN_DIR/model.pt of an online model")
    p.add_argument("-o", "--output", required=True, type=Path, help="model.onnx")
    p.add_argument("--float16", action="store_true", help="store weights as float16 (half the size; parity re-checked)")
    p.add_argument("--parity-frames", type=_positive_int, default=300,
                   help="frames of a plausible IMU stream on which onnxruntime and torch are compared (default 300)")
    p.add_argument("--chunk", action="store_true",
                   help="also write the chunk companion OUTPUT_STEM.chunk.onnx (T frames per call, same weights and "
                        "state: 'poseaug stream --replay --speed 0' runs it several times faster)")
    p.add_argument("--json", action="store_true", help="print the export report as JSON")
    p.set_defaults(func=_export)

    p = g.add_parser("quantize", help="a lower-latency copy of a streaming export: int8 LSTM weights (onnxruntime "
                                      "dynamic quantization; accuracy to be checked, e.g. benchmarks/model_cards.py)")
    p.add_argument("model", type=Path, help="model.onnx from 'poseaug transpose export-onnx'")
    p.add_argument("-o", "--output", required=True, type=Path, help="the quantized model.onnx")
    p.add_argument("--parity-frames", type=_positive_int, default=600,
                   help="frames of a plausible IMU stream on which the copy is compared with the source (default 600)")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.set_defaults(func=_quantize)

    bench = groups.group("bench", "benchmarks")
    p = bench.add_parser("onnx", help="per-frame latency of the ONNX streaming model vs torch (one thread)")
    p.add_argument("--model", required=True, type=Path, help="model.onnx from 'poseaug transpose export-onnx'")
    p.add_argument("--ckpt", type=Path, default=None, help="its model.pt (torch side and a parity check; default untrained)")
    p.add_argument("--frames", type=argtypes.positive_int, default=3000,
                   help="frames timed per runtime (default 3000)")
    p.add_argument("--warmup", type=argtypes.non_negative_int, default=200,
                   help="frames run before timing starts, not counted (default 200)")
    p.add_argument("--threads", type=argtypes.positive_int, default=1,
                   help="intra-op threads of onnxruntime and torch (default 1, as the live loop uses)")
    p.add_argument("--json", action="store_true", help="print the result as one JSON object")
    p.add_argument("-o", "--output", type=Path, default=None, help="also write the JSON here")
    p.set_defaults(func=_bench)

    ds = groups.group("dataset", "build and inspect training sets of motion sequences")
    p = ds.add_parser("generate", help="a dataset of generated motion of every kind (no third-party data)")
    p.add_argument("-o", "--output", required=True, type=Path, metavar="DATASET_DIR",
                   help="dataset folder to write (re-running with the same plan keeps the clips already there)")
    p.add_argument("--minutes", type=float, required=True, help="total duration of the clips (minutes)")
    p.add_argument("--seed", type=int, default=0, help="seed of the clip plan and of every clip (default 0)")
    p.add_argument("--split", type=float, nargs=3, default=(0.8, 0.1, 0.1), metavar=("TRAIN", "VAL", "TEST"),
                   help="fractions of clips in the train, val and test splits (default 0.8 0.1 0.1)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_generate)


def _train(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from poseaug_stream.errors import InputError
    from poseaug_stream.mocap.train import TrainConfig, train

    overrides = {k: v for k, v in {
        "variant": args.variant, "imu_noise": args.imu_noise, "jitter": args.jitter, "epochs": args.epochs,
        "batch_size": args.batch_size, "window": args.window, "lr": args.lr, "seed": args.seed,
        "max_minutes": args.max_minutes, "max_cpu_minutes": args.max_cpu_minutes, "threads": args.threads, "device": args.device,
        "hidden": None if args.hidden is None else tuple(args.hidden)}.items() if v is not None}
    if args.resume:
        allowed = {"epochs", "max_minutes", "max_cpu_minutes", "threads"}
        if set(overrides) - allowed:
            raise InputError(None, "--resume", f"continues with the run's saved settings; only {sorted(allowed)} may change "
                             f"(got {sorted(set(overrides) - allowed)})")
    try:
        config = TrainConfig(**overrides)
    except ValueError as exc:
        raise InputError(None, "options", str(exc)) from None
    cache = None if args.no_cache else (args.cache_dir if args.cache_dir is not None else "default")
    if args.resume:
        from poseaug_stream.mocap.train import STATE_FILE, load_train_state

        saved = load_train_state(args.out / STATE_FILE)["config"]
        keep = {k: v for k, v in overrides.items() if k in ("max_minutes", "max_cpu_minutes", "threads")}
        config = replace(saved, **keep)
        if args.data is None:
            args.data = _run_dataset(args.out)
    elif args.data is None:
        raise InputError(None, "--data", "required (the dataset folder to train on) unless --resume continues a run")
    result = train(args.data, args.out, config, resume=args.resume, epochs=args.epochs if args.resume else None,
                   progress=not args.no_progress, cache_dir=cache)
    if result.best:
        b = result.best
        print(f"{args.out}: best epoch {b['epoch']}" + (f", val angular {b['val_ang_deg']:.2f} deg, positional "
              f"{b['val_pos_cm']:.2f} cm" if "val_ang_deg" in b else "") + (" (stopped at the time budget)" if result.stopped_early else ""))
    return 0


def _run_dataset(run_dir: Path) -> Path:
    """The dataset folder a run was trained on, as its config.json records it."""
    import json

    from poseaug_stream.errors import InputError

    path = run_dir / "config.json"
    try:
        data = json.loads(path.read_text())["data"]["data"]
    except (OSError, ValueError, KeyError, TypeError):
        raise InputError(path, "data.data", "no dataset recorded for this run: give --data") from None
    if not isinstance(data, str):
        raise InputError(path, "data.data", "no dataset recorded for this run: give --data")
    return Path(data)


def _eval(args: argparse.Namespace) -> int:
    import torch

    from poseaug_stream.mocap.evaluate import evaluate_dataset, evaluate_dip, format_table
    from poseaug_stream.mocap.model import load_model
    from poseaug_stream.utils.atomic import atomic_write_json

    torch.set_num_threads(args.threads)
    if args.model is not None:
        from poseaug_stream.mocap.predictors import OnnxPredictor

        net = OnnxPredictor(args.model, threads=1)  # one intra-op thread: what the live loop uses
        extra, source, variant = net.training, args.model, net.streamer.config.variant
    else:
        net, extra = load_model(args.ckpt)
        source, variant = args.ckpt, net.config.variant
    smpl = None
    if args.smpl is not None:
        from poseaug_stream.body.smpl_model import load_smpl

        smpl = load_smpl(args.smpl)
    if args.dip is not None:
        report = evaluate_dip(net, args.dip, smpl=smpl, progress=args.progress)
    else:
        noise, why = _eval_noise(args.imu_noise, extra, source)
        report = evaluate_dataset(net, args.data, args.split, noise, args.seed, smpl=smpl, progress=args.progress,
                                  imu_noise_from=why)
    data = {**report.as_json(), "model": str(source), "runtime": "onnx" if args.model is not None else "torch",
            "variant": variant}
    if args.output is not None:
        atomic_write_json(args.output, data)
    if args.json:
        print(json.dumps(data))
    else:
        print(format_table(report))
    return 0


def _eval_noise(choice: str, extra: dict, ckpt: Path) -> tuple[str, str]:
    """The noise preset ``transpose eval --data`` scores with, and why (for the summary)."""
    from poseaug_stream.errors import InputError
    from poseaug_stream.mocap.evaluate import training_imu_noise

    if choice != "training":
        return choice, "as given (--imu-noise)"
    try:
        trained = training_imu_noise(extra, ckpt)
    except InputError as exc:
        raise InputError(exc.source, exc.field, f"{exc.reason}; choose the noise with --imu-noise none|realistic") from None
    if trained is None:
        log.warning("%s: the model's metadata has no training noise setting; scoring without IMU noise "
                    "(--imu-noise realistic to add it)", ckpt)
        return "none", "default: the model's metadata has no training noise setting"
    return trained, "the model's training setting"


def _export(args: argparse.Namespace) -> int:
    from poseaug_stream.mocap.model import load_model
    from poseaug_stream.mocap.onnx_export import chunk_path, export_chunk_onnx, export_onnx

    net, extra = load_model(args.ckpt)
    meta = {"poseaug.source_ckpt": args.ckpt.name, "poseaug.training": json.dumps(extra, sort_keys=True)}
    reports = [export_onnx(net, args.output, float16=args.float16, parity_frames=args.parity_frames, metadata=meta)]
    if args.chunk:
        reports.append(export_chunk_onnx(net, chunk_path(args.output), float16=args.float16,
                                         parity_frames=args.parity_frames, metadata=meta))
    for report in reports:
        if args.json:
            print(json.dumps(report.as_json()))
        else:
            print(f"{report.path}: {report.size_bytes / 1e6:.2f} MB{' (float16 weights)' if report.float16 else ''}, "
                  f"parity over {report.parity_frames} frames: rotations {report.parity_rot_max_abs:.2g}, "
                  f"translation {report.parity_trans_max_abs:.2g} m")
    return 0


def _quantize(args: argparse.Namespace) -> int:
    from poseaug_stream.mocap.onnx_quantize import quantize_lstm_int8

    report = quantize_lstm_int8(args.model, args.output, parity_frames=args.parity_frames)
    if args.json:
        print(json.dumps(report.as_json()))
    else:
        print(f"{report.path}: {report.size_bytes / 1e6:.2f} MB (from {report.source_size_bytes / 1e6:.2f} MB), "
              f"{report.quantized_lstms} LSTMs int8; against the source over {report.parity_frames} frames: "
              f"rotations {report.parity_rot_max_abs:.2g}, translation {report.parity_trans_max_abs:.2g} m")
    return 0


def _bench(args: argparse.Namespace) -> int:
    from poseaug_stream.mocap.bench import bench_streaming
    from poseaug_stream.utils.atomic import atomic_write_json

    result = bench_streaming(args.model, ckpt=args.ckpt, frames=args.frames, warmup=args.warmup, threads=args.threads)
    if args.output is not None:
        atomic_write_json(args.output, result)
    if args.json:
        print(json.dumps(result))
    else:
        print(f"onnxruntime per frame: p50 {result['p50_ms']:.3f} ms, p99 {result['p99_ms']:.3f} ms; "
              f"torch p50 {result['torch_p50_ms']:.3f} ms ({result['speedup_p50']:.1f}x)", file=sys.stdout)
    return 0


def _generate(args: argparse.Namespace) -> int:
    from poseaug_stream.data.procedural_dataset import generate_dataset

    index = generate_dataset(args.output, args.minutes, args.seed, split=tuple(args.split), progress=not args.no_progress)
    counts = ", ".join(f"{s} {len(index.files(s))} ({index.duration_s(s) / 60:.1f} min)" for s in ("train", "val", "test"))
    print(f"{index.root}: {len(index.ok)} generated clips ({counts})")
    return 0
