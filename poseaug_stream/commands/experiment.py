"""``poseaug experiment run|plan|report``: the augmentation study (NoAug, Jitter, PoseAugment, ablations)."""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from pathlib import Path

from poseaug_stream.utils.signals import stoppable


def register(groups) -> None:
    g = groups.group("experiment", "the augmentation study: TransPose trained with NoAug, Jitter, PoseAugment "
                                   "and its ablations, over seeds")
    p = g.add_parser("run", help="run (or resume) a whole study: data, VAEs, copies, physics, every TransPose run",
                     description="Run every arm of CONFIG over its seeds into RESULTS_DIR: results.json, results.md "
                     "(NoAug absolute, the others relative, mean +- std over seeds), error_vs_factor_*.png, "
                     "each run's training log under runs/. Resumable: run the same command again after an "
                     "interruption; only what is missing or changed runs. Ctrl-C or SIGTERM stops it within "
                     "seconds (running runs keep their last epoch, finished ones are recorded; exit 130/143); "
                     "a second Ctrl-C stops at once. A config with [[basic_sets]] (a suite, e.g. "
                     "examples/experiment_bandai_prior.toml) runs one such study per basic set into RESULTS_DIR/<set>/, "
                     "then its [reference] (with --corpus-source) into RESULTS_DIR/reference/, and combines them in "
                     "RESULTS_DIR/results.md and results.json.")
    p.add_argument("config", type=Path, metavar="CONFIG", help="study config (TOML), e.g. examples/experiment_bandai.toml")
    p.add_argument("-o", "--output", required=True, type=Path, metavar="RESULTS_DIR",
                   help="the study's folder: state.json, results, runs/, vae/, cache/ (the same folder resumes)")
    p.add_argument("--quick", action="store_true",
                   help="the config's [quick] profile: generated motion, tiny budgets; checks the machinery, not the numbers")
    p.add_argument("--profile", default=None, metavar="NAME", help="the config's [profiles.NAME] merged over it")
    p.add_argument("--dip", type=Path, default=None, metavar="DIP_DIR",
                   help="also evaluate every run on the DIP-IMU test split (subjects s_09, s_10)")
    p.add_argument("--corpus-source", type=Path, default=None, metavar="CORPUS_DATA_DIR",
                   help="a suite's [reference]: the corpus's motion folder (e.g. Bandai-Namco-Research-Motiondataset-2/"
                   "data); without it the reference is skipped and the report says how to add it")
    p.add_argument("--seeds", type=int, nargs="+", default=None, help="override the config's seeds")
    p.add_argument("--jobs", type=int, default=None, metavar="N",
                   help="TransPose runs trained at once, one process each (overrides [study] jobs; "
                   "results do not depend on it)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars (log lines only)")
    p.set_defaults(func=_run)

    p = g.add_parser("plan", help="the units a study will run, their sizes and (with --rates-from) a runtime estimate",
                     description="List every unit CONFIG's study will run (VAE, augmentation, physics, each "
                     "TransPose run) with its work (training frames x epochs, or output frames); with --rates-from, "
                     "its CPU and wall minutes at the rates an earlier study measured. Prepares the data to know "
                     "its sizes; trains nothing.")
    p.add_argument("config", type=Path, metavar="CONFIG", help="study config (TOML)")
    p.add_argument("-o", "--output", required=True, type=Path, metavar="RESULTS_DIR",
                   help="where the data is prepared (the same folder 'run' will use)")
    p.add_argument("--quick", action="store_true", help="plan the config's [quick] profile")
    p.add_argument("--profile", default=None, metavar="NAME", help="plan the config's [profiles.NAME]")
    p.add_argument("--seeds", type=int, nargs="+", default=None, help="override the config's seeds")
    p.add_argument("--jobs", type=int, default=None, metavar="N", help="runs at once for the wall estimate")
    p.add_argument("--rates-from", type=Path, default=None, metavar="DIR",
                   help="a study's (or suite's) results folder whose measured costs (state.json) give the rates")
    p.add_argument("--corpus-source", type=Path, default=None, metavar="CORPUS_DATA_DIR",
                   help="a suite's [reference] corpus folder: built (as 'run' would) to size the reference")
    p.set_defaults(func=_plan)

    p = g.add_parser("report", help="rewrite results.json, results.md and the plots from a study's state",
                     description="Rewrite RESULTS_DIR's results.json, results.md and plots from its state.json "
                     "(e.g. after an interrupted run): the tables are over the finished runs, and a 'Not finished' "
                     "section names the arms and seeds still missing and the command that finishes them. "
                     "Trains nothing.")
    p.add_argument("config", type=Path, metavar="CONFIG", help="the study config the results were run with (TOML)")
    p.add_argument("-o", "--output", required=True, type=Path, metavar="RESULTS_DIR", help="the study's folder")
    p.add_argument("--quick", action="store_true", help="the results are of the config's [quick] profile")
    p.add_argument("--profile", default=None, metavar="NAME", help="the results are of the config's [profiles.NAME]")
    p.add_argument("--seeds", type=int, nargs="+", default=None, help="the seeds the study was run with, if overridden")
    p.add_argument("--dip", type=Path, default=None, metavar="DIP_DIR",
                   help="include the DIP-IMU evaluations (the folder the study was run with)")
    p.set_defaults(func=_report)


def _config(args: argparse.Namespace):
    """The study or suite (:class:`~poseaug_stream.study.suite.SuiteConfig`) of CONFIG, with
    the command line's overrides."""
    from poseaug_stream.errors import InputError
    from poseaug_stream.study.config import with_jobs, with_seeds
    from poseaug_stream.study.suite import SuiteConfig, load_any

    config = load_any(args.config, quick=args.quick, profile=args.profile)
    for flag, value, change in (("--seeds", args.seeds, lambda c, v: with_seeds(c, tuple(v))),
                                ("--jobs", getattr(args, "jobs", None), with_jobs)):
        if value is not None:
            try:
                config = config.map(lambda c: change(c, value)) if isinstance(config, SuiteConfig) else change(config, value)
            except ValueError as exc:
                raise InputError(None, flag, str(exc)) from None
    if getattr(args, "corpus_source", None) is not None and not isinstance(config, SuiteConfig):
        raise InputError(args.config, "--corpus-source", "only a suite ([[basic_sets]] and [reference]) trains a reference")
    return config


def _command() -> str:
    return "poseaug " + " ".join(shlex.quote(a) for a in sys.argv[1:])


@stoppable("what finished is kept: run the same command again to resume")
def _run(args: argparse.Namespace) -> int:
    from poseaug_stream.study.report import TABLE_FILE, format_table, missing_line
    from poseaug_stream.study.scheduler import run_study
    from poseaug_stream.study.suite import SuiteConfig

    config = _config(args)
    if isinstance(config, SuiteConfig):
        return _run_suite(args, config)
    results = run_study(config, args.output, dip=args.dip, progress=not args.no_progress, command=_command())
    print(format_table(results, "test"))
    print(f"wrote {args.output / TABLE_FILE} and results.json; {len(results['failures'])} failed runs")
    if missing_line(results):
        print(missing_line(results))
    return 1 if results["failures"] else 0


def _run_suite(args: argparse.Namespace, suite) -> int:
    from poseaug_stream.study.report import format_table
    from poseaug_stream.study.suite_report import TABLE_FILE
    from poseaug_stream.study.suite_runner import SuiteRunner

    runner = SuiteRunner(suite, args.output, corpus_source=args.corpus_source, dip=args.dip,
                         progress=not args.no_progress, command=_command())
    combined = runner.run_all()
    failed = 0
    for s in combined["sets"]:
        results = json.loads((Path(s["dir"]) / "results.json").read_text(encoding="utf-8"))
        print(f"## {s['name']}\n{format_table(results, 'test')}\n")
        failed += len(s["failures"])
    ref = combined["reference"]
    print(f"reference: {ref['status']}" + (f" ({ref['reason']})" if ref.get("reason") else ""))
    print(f"wrote {args.output / TABLE_FILE} and results.json (and each basic set's folder); {failed} failed runs")
    missing = sum(len(s.get("missing", [])) for s in combined["sets"])
    if missing:
        print(f"{missing} runs not finished: finish them with `{_command()}`")
    return 1 if failed else 0


def _rates(args: argparse.Namespace) -> dict:
    from poseaug_stream.study.report import measured_rates
    from poseaug_stream.study.suite_runner import suite_units

    return {} if args.rates_from is None else measured_rates(suite_units(args.rates_from))


def _print_plan(rows: list, rates: dict, jobs: int) -> tuple[float, float, list]:
    """The plan's rows with their estimates; returns (CPU s, wall s, units without a rate)."""
    from poseaug_stream.study.report import estimate_study

    cpu = estimate_study(rows, rates, "cpu")
    wall = estimate_study(rows, rates, "wall", jobs=jobs)
    print(f"{'unit':<40} {'work':>14} {'cpu min':>9} {'wall min':>9}")
    for c, w in zip(cpu["units"], wall["units"]):
        fmt = lambda s: "-" if s is None else f"{s / 60:.1f}"  # noqa: E731
        print(f"{c['key']:<40} {c['work']:>14,} {fmt(c['seconds']):>9} {fmt(w['seconds']):>9}")
    return cpu["total_s"], wall["total_s"], cpu["missing"]


def _plan(args: argparse.Namespace) -> int:
    from poseaug_stream.study.scheduler import plan_study
    from poseaug_stream.study.suite import SuiteConfig

    config = _config(args)
    rates = _rates(args)
    if isinstance(config, SuiteConfig):
        return _plan_suite(args, config, rates)
    cpu, wall, missing = _print_plan(plan_study(config, args.output), rates, config.study.jobs)
    if rates:
        print(f"total: {cpu / 3600:.2f} CPU hours, {wall / 3600:.2f} wall hours "
              f"({config.study.jobs} runs at once) at the measured "
              f"rates of {args.rates_from}" + (f" (no rate for {missing})" if missing else ""))
    return 0


def _plan_suite(args: argparse.Namespace, suite, rates: dict) -> int:
    from poseaug_stream.study.suite_runner import plan_suite

    plan = plan_suite(suite, args.output, args.corpus_source)
    jobs = suite.base.study.jobs
    total_cpu = total_wall = 0.0
    missing: set = set()
    for s in plan["sets"]:
        print(f"== basic set {s['name']!r} ({args.output / s['slug']})")
        cpu, wall, miss = _print_plan(s["rows"], rates, jobs)
        total_cpu, total_wall = total_cpu + cpu, total_wall + wall
        missing.update(miss)
        if rates:
            print(f"subtotal: {cpu / 3600:.2f} CPU hours, {wall / 3600:.2f} wall hours\n")
    ref = plan["reference"]
    if ref["rows"]:
        print("== reference")
        cpu, wall, miss = _print_plan(ref["rows"], rates, min(jobs, len(suite.reference.seeds)))
        total_cpu, total_wall = total_cpu + cpu, total_wall + wall
        missing.update(miss)
        if rates:
            print(f"subtotal: {cpu / 3600:.2f} CPU hours, {wall / 3600:.2f} wall hours\n")
    else:
        print(f"== reference: not planned ({ref['reason']}; give --corpus-source to size it)")
    if rates:
        print(f"total: {total_cpu / 3600:.2f} CPU hours, {total_wall / 3600:.2f} wall hours "
              f"({jobs} runs at once) at the measured rates of {args.rates_from}"
              + (f" (no rate for {sorted(missing)})" if missing else ""))
    return 0


def _report(args: argparse.Namespace) -> int:
    from poseaug_stream.study.report import TABLE_FILE, missing_line, write_report
    from poseaug_stream.study.scheduler import StudyRunner
    from poseaug_stream.study.suite import SuiteConfig
    from poseaug_stream.study.suite_runner import SuiteRunner

    config = _config(args)
    if isinstance(config, SuiteConfig):
        combined = SuiteRunner(config, args.output, dip=args.dip, progress=False).report()
        missing = sum(len(s.get("missing", [])) for s in combined["sets"])
        print(f"wrote {args.output / TABLE_FILE} and each basic set's; reference {combined['reference']['status']}"
              + (f"; {missing} runs not finished" if missing else ""))
        return 0
    runner = StudyRunner(config, args.output, dip=args.dip, progress=False)
    results = write_report(runner.record())
    print(f"wrote {args.output / TABLE_FILE}" + (f"; {missing_line(results)}" if missing_line(results) else ""))
    return 0
