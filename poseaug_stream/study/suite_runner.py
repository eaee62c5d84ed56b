"""Running, planning and reporting a suite (:mod:`.suite`): every basic set's study, then the reference.

``DIR/<slug>/`` is each basic set's study folder, exactly what ``StudyRunner`` makes for a single
study; ``DIR/reference/`` the reference's (:mod:`.reference`); ``DIR/results.json`` and
``DIR/results.md`` combine them (:mod:`.suite_report`). Everything resumes unit by unit: running
the same command again continues where it stopped, and a finished suite trains nothing.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

from poseaug_stream.errors import InputError
from poseaug_stream.study.reference import (
    CORPUS_DIR, corpus_fingerprint, evaluate_reference, reference_config, train_reference,
)
from poseaug_stream.study.scheduler import StudyRunner, plan_study
from poseaug_stream.study.state import STATE_FILE, StudyLock, StudyState
from poseaug_stream.study.suite import REFERENCE_DIR, BasicSetStudy, SuiteConfig
from poseaug_stream.utils import signals

log = logging.getLogger(__name__)


class SuiteRunner:
    """Runs (or resumes) a suite into ``results_dir``; see the module docstring.

    ``corpus_source``: the reference corpus's motion folder (``--corpus-source``; else the
    config's ``[reference] source``; neither: the reference is skipped and the report says how
    to add it)."""

    def __init__(self, suite: SuiteConfig, results_dir: str | Path, corpus_source: str | Path | None = None,
                 dip: str | Path | None = None, progress: bool = True, command: str | None = None):
        self.suite = suite
        self.root = Path(results_dir)
        self.dip = dip
        self.progress = progress
        self.command = command
        self.corpus_source = None if corpus_source is None else Path(corpus_source)
        if self.corpus_source is not None:
            if suite.reference is None:
                raise InputError(suite.source, "--corpus-source", "the config has no [reference] to train on it")
            if not self.corpus_source.is_dir():
                raise InputError(self.corpus_source, "--corpus-source", "no such folder (the corpus's motion files)")
        self.root.mkdir(parents=True, exist_ok=True)

    def set_runner(self, basic_set: BasicSetStudy) -> StudyRunner:
        return StudyRunner(basic_set.config, self.root / basic_set.slug, self.dip, self.progress, self.command)

    def reference_source(self) -> tuple[Path | None, str]:
        """The corpus folder the reference trains on, or None and why not."""
        ref = self.suite.reference
        if ref is None:
            return None, "the config has no [reference]"
        if self.corpus_source is not None:
            return self.corpus_source, ""
        if ref.source:
            if Path(ref.source).is_dir():
                return Path(ref.source), ""
            log.warning("reference skipped: its source folder %s is not there", ref.source)
            return None, f"its source folder {ref.source} is not there"
        return None, "no --corpus-source was given"

    def run_all(self) -> dict[str, Any]:
        """Every basic set's study in config order, the reference, then the combined report."""
        from poseaug_stream.study.report import write_report
        from poseaug_stream.study.suite_report import write_suite_report

        with signals.handle_signals(), StudyLock(self.root):
            results = [self.set_runner(bs).run_all() for bs in self.suite.sets]
            source, why = self.reference_source()
            reference = self._earlier_reference(why)
            if source is not None:
                models, ref_results = train_reference(self.suite.base, self.suite.name, source,
                                                      self.root / REFERENCE_DIR, self.progress, self.command)
                reference = {"status": "done" if models else "failed", "reason": "" if models else
                             "no reference run finished", "source": str(source), "results": ref_results}
                for i, bs in enumerate(self.suite.sets):
                    runner = self.set_runner(bs)
                    with StudyLock(runner.root):
                        for model in models:
                            evaluate_reference(runner, model)
                        results[i] = write_report(runner.record(), started=results[i]["started"],
                                                  failures=results[i]["failures"])
            return write_suite_report(self, results, reference)

    def report(self) -> dict[str, Any]:
        """Rewrite every basic set's report and the combined one from the states (trains nothing)."""
        from poseaug_stream.study.report import write_report
        from poseaug_stream.study.suite_report import write_suite_report

        started = [(self.root / bs.slug / STATE_FILE).is_file() for bs in self.suite.sets]
        if not any(started):
            raise InputError(self.root, None, f"no basic set of this suite has run here (no */{STATE_FILE})")
        results = [write_report(self.set_runner(bs).record()) if ok else None
                   for bs, ok in zip(self.suite.sets, started)]
        return write_suite_report(self, results, self._earlier_reference(self.reference_source()[1]))

    def _earlier_reference(self, why: str) -> dict[str, Any]:
        """The reference as an earlier run left it (its report rewritten), or "skipped" with ``why``
        when it never ran."""
        from poseaug_stream.study.report import write_report

        ref_root = self.root / REFERENCE_DIR
        if self.suite.reference is None or not (ref_root / STATE_FILE).is_file():
            return {"status": "skipped", "reason": why}
        cfg = reference_config(self.suite.base, self.suite.name, ref_root / "cache" / CORPUS_DIR)
        ref_results = write_report(StudyRunner(cfg, ref_root, progress=False).record())
        done = any(r["status"] == "done" for r in ref_results["runs"])
        return {"status": "done (earlier run)" if done else "not finished", "results": ref_results,
                "reason": f"{why}: the rows are those of an earlier run, not checked against the corpus again"}


def plan_suite(suite: SuiteConfig, results_dir: str | Path, corpus_source: str | Path | None = None,
               progress: bool = False) -> dict[str, Any]:
    """Every unit of every basic set (:func:`~.scheduler.plan_study`, data prepared in
    ``DIR/<slug>``) and of the reference (its corpus built in ``DIR/reference`` when its folder
    is known, to size it) -> ``{"sets": [{name, slug, rows}], "reference": {rows, reason}}``."""
    root = Path(results_dir)
    runner = SuiteRunner(suite, root, corpus_source, progress=progress)
    sets = [{"name": bs.name, "slug": bs.slug, "rows": plan_study(bs.config, root / bs.slug, progress)}
            for bs in suite.sets]
    source, why = runner.reference_source()
    reference: dict[str, Any] = {"rows": [], "reason": why}
    if source is not None:
        reference["rows"] = _plan_reference(suite, root / REFERENCE_DIR, source, progress)
    return {"sets": sets, "reference": reference}


def _plan_reference(suite: SuiteConfig, root: Path, source: Path, progress: bool) -> list[dict[str, Any]]:
    """The reference's runs (the corpus built to size them, as the run would) and its evaluations."""
    from poseaug_stream.data.corpus import load_corpus_config
    from poseaug_stream.data.dataset import build_dataset

    ref = suite.reference
    corpus = load_corpus_config(ref.corpus)
    corpus_root = root / "cache" / CORPUS_DIR
    index = build_dataset([source], corpus_root, corpus.build_config(), workers=ref.workers, progress=progress,
                          selection=corpus.selection)
    train = int(sum(e.frames or 0 for e in index.ok if e.split == "train"))
    rows = [{"unit": "run", "key": f"reference/run/noaug/s{seed}", "work": train * ref.epochs, "frames": train,
             "epochs": ref.epochs} for seed in ref.seeds]
    rows += [{"unit": "eval", "key": f"{bs.slug}/reference/s{seed}", "work": 1} for bs in suite.sets
             for seed in ref.seeds]
    corpus_fingerprint(corpus, source)  # the run's check that the folder has clips the rule selects
    return rows


def suite_units(root: str | Path) -> dict[str, dict[str, Any]]:
    """Every unit record of a study folder, or of a suite folder (its basic sets' and reference's
    studies, keys suffixed ``@<folder>`` so they stay apart), for measured rates."""
    root = Path(root)
    if (root / STATE_FILE).is_file():
        return StudyState(root / STATE_FILE).units
    units = {}
    for state in sorted(root.glob(f"*/{STATE_FILE}")):
        units.update({f"{k}@{state.parent.name}": v for k, v in StudyState(state).units.items()})
    if not units:
        raise InputError(root, None, f"neither a study nor a suite folder (no {STATE_FILE} in it or its folders)")
    return units


__all__ = ["SuiteRunner", "plan_suite", "suite_units"]
