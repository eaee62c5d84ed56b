"""``poseaug dataset build|merge|info``: training sets from folders of BVH, AMASS and DIP files."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

SUMMARY_PNG = "summary.png"
SUMMARY_JSON = "summary.json"


def register(groups) -> None:
    g = groups.group("dataset", "build and inspect training sets of motion sequences")
    p = g.add_parser("build", help="import folders/globs of BVH, AMASS .npz and DIP .pkl files into a dataset",
                     description="Import every motion file under SRC (folders recursively, globs, files) at one "
                     "frame rate into DATASET_DIR/sequences/*.npz with an index.json (duration, fps, source, "
                     "name tags, a seeded train/val/test split by file) and a one-page summary (summary.png, "
                     "summary.json: minutes per split and per tag). A corpus config (--config) holds the "
                     "include/exclude rule and the name-tag pattern. Bad files are recorded and skipped; an "
                     "interrupted build resumes where it stopped (a rerun imports only what is missing).")
    p.add_argument("sources", nargs="+", metavar="SRC", help="folder, glob ('data/**/*.bvh') or file")
    p.add_argument("-o", "--output", required=True, type=Path, metavar="DATASET_DIR", help="dataset folder to write")
    p.add_argument("--config", type=Path, default=None, metavar="CORPUS.toml",
                   help="corpus config: [corpus] include/exclude globs and tags pattern, [build] settings "
                        "(e.g. examples/corpus_bandai_ds2.toml); options given here override its [build]")
    p.add_argument("--include", action="append", default=None, metavar="GLOB",
                   help="take only files whose name or relative path matches (repeatable; adds to --config's)")
    p.add_argument("--exclude", action="append", default=None, metavar="GLOB",
                   help="never take files whose name or relative path matches (repeatable; adds to --config's)")
    p.add_argument("--tags", default=None, metavar="REGEX",
                   help="regular expression with named groups matched on each file stem, e.g. "
                        "'_(?P<content>.+)_(?P<style>[^_]+)_\\d+$' (replaces --config's)")
    p.add_argument("--workers", type=int, default=1, help="parallel import processes (default 1)")
    p.add_argument("--fps", type=float, default=None, help="output frame rate in Hz (default 60)")
    p.add_argument("--seed", type=int, default=None, help="split seed (default 0)")
    p.add_argument("--split", type=float, nargs=3, default=None, metavar=("TRAIN", "VAL", "TEST"),
                   help="split fractions (default 0.8 0.1 0.1)")
    p.add_argument("--mapping", type=Path, default=None, help="BVH joint mapping file for every BVH (default: detect)")
    p.add_argument("--unit", choices=("m", "cm", "mm", "in", "ft", "cmu"), default=None, help="BVH length unit")
    p.add_argument("--json", action="store_true", help="print the summary as JSON instead of text")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_build)

    p = g.add_parser("merge", help="one dataset over the splits of others, each keeping its own split",
                     description="Write DATASET_DIR/index.json over the sequences of other datasets (nothing is "
                     "copied): every part keeps its own train/val/test split, so a test split never leaks into "
                     "training. PART is a dataset folder, optionally with the splits to take (DIR:train,val) and a training "
                     "weight (DIR:train,val@8 lists its train sequences 8 times; val and test once).")
    p.add_argument("parts", nargs="+", metavar="PART",
                   help="dataset folder, or DIR:SPLIT[,SPLIT][@K] (e.g. data/bandai:train,val@8)")
    p.add_argument("-o", "--output", required=True, type=Path, metavar="DATASET_DIR", help="merged dataset folder to write")
    p.add_argument("--json", action="store_true", help="print the summary as JSON instead of text")
    p.set_defaults(func=_merge)

    p = g.add_parser("info", help="files, durations, minutes per tag and skipped files of a dataset",
                     description="Summarise a dataset built by 'poseaug dataset build': files and minutes per "
                     "split and per name tag (content, style, ...), the exclusion rule and the bad files.")
    p.add_argument("dataset", type=Path, help="dataset folder (or its index.json)")
    p.add_argument("--json", action="store_true", help="print JSON instead of text")
    p.add_argument("--plot", type=Path, default=None, metavar="PNG", help="also draw the one-page summary here")
    p.set_defaults(func=_info)


def _build(args: argparse.Namespace) -> int:
    from poseaug_stream.data.corpus import CorpusConfig, SourceSelection, load_corpus_config
    from poseaug_stream.data.dataset import build_dataset
    from poseaug_stream.data.dataset_summary import dataset_summary, plot_dataset_summary
    from poseaug_stream.errors import InputError
    from poseaug_stream.utils.atomic import atomic_write_json

    corpus = (load_corpus_config(args.config) if args.config is not None
              else CorpusConfig(Path("."), "", SourceSelection(), {}))
    base = corpus.selection
    try:
        config = corpus.build_config(fps=args.fps, seed=args.seed, unit=args.unit, split=args.split,
                                     mapping=None if args.mapping is None else str(args.mapping.resolve()))
        selection = SourceSelection(base.include + tuple(args.include or ()), base.exclude + tuple(args.exclude or ()),
                                    args.tags if args.tags is not None else base.tags)
    except (TypeError, ValueError) as exc:
        raise InputError(args.config, "build" if args.config else "options", str(exc)) from None
    if args.workers < 1:
        raise InputError(None, "--workers", f"must be >= 1, got {args.workers}")
    index = build_dataset(args.sources, args.output, config, workers=args.workers,
                          progress=not args.no_progress, selection=selection)
    info = dataset_summary(index)
    atomic_write_json(index.root / SUMMARY_JSON, info)
    if index.ok:
        plot_dataset_summary(info, index.root / SUMMARY_PNG)
    _print(info, args.json)
    return 0


def _merge(args: argparse.Namespace) -> int:
    from poseaug_stream.data.dataset_merge import merge_datasets, parse_part
    from poseaug_stream.data.dataset_summary import dataset_summary, plot_dataset_summary
    from poseaug_stream.utils.atomic import atomic_write_json

    index = merge_datasets([parse_part(spec) for spec in args.parts], args.output)
    info = dataset_summary(index)
    atomic_write_json(index.root / SUMMARY_JSON, info)
    plot_dataset_summary(info, index.root / SUMMARY_PNG)
    _print(info, args.json)
    return 0


def _print(info: dict, as_json: bool) -> None:
    if as_json:
        print(json.dumps(info))
        return
    parts = ", ".join(f"{s} {v['files']} ({v['duration_s'] / 60:.1f} min)" for s, v in info["splits"].items())
    print(f"{info['dataset']}: {info['files']} sequences, {info['minutes']:.1f} min ({parts}), "
          f"{info['skipped']} skipped")
    excluded = (info.get("selection") or {}).get("excluded", {})
    for rule, n in excluded.items():
        print(f"  excluded by {rule}: {n} files")
    for key, values in info["by_tag"].items():
        print(f"  {key}: " + ", ".join(f"{v} {m['minutes']:.1f} min" for v, m in values.items()))
    for bad in info["bad_files"]:
        print(f"  {bad['status']}: {bad['source']}: {bad['reason']}")


def _info(args: argparse.Namespace) -> int:
    from poseaug_stream.data.dataset import load_dataset
    from poseaug_stream.data.dataset_summary import dataset_summary, plot_dataset_summary

    info = dataset_summary(load_dataset(args.dataset))
    if args.plot is not None:
        plot_dataset_summary(info, args.plot)
    _print(info, args.json)
    return 0
