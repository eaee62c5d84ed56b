"""The augmentation study: does PoseAugment make TransPose better than no augmentation and Jitter?

For each arm (NoAug, Jitter, PoseAugment at 1x..4x, the no-physics and MVAE-decoder ablations)
the study builds the training set, trains TransPose on it, evaluates it on a fixed test set
(and DIP-IMU when given), repeats over seeds and writes a table and plots. A PoseAugment arm's
VAE is trained on the basic set ("self") or a pretrained motion prior ("prior"). Modules:
``config`` (the TOML file as dataclasses), ``data`` (basic/val/test sets), ``arms`` (variants
and their training sets), ``prior`` (the pretrained VAE's checks), ``scheduler`` (which units
run, in what order, in which process, resumable), ``units`` (each unit's work), ``state``
(``state.json`` and the unit bookkeeping), ``fingerprints`` (what makes a recorded unit still
valid), ``record`` (a study's results as one record) and ``report`` (results, table, plots,
costs and the runtime estimate; it reads a record, never the scheduler).

A config with ``[[basic_sets]]`` is a *suite*: one study per basic set and a reference trained
on a whole corpus, combined in one report: ``suite`` (its config), ``suite_runner``,
``reference``, ``suite_report``.

Entry points::

    from poseaug_stream.study import load_config, run_study
    results = run_study(load_config("examples/experiment_bandai.toml"), "out/study")

    from poseaug_stream.study import SuiteRunner, load_suite
    SuiteRunner(load_suite("examples/experiment_bandai_prior.toml"), "out/suite", corpus_source=DS2).run_all()

or ``poseaug experiment run CONFIG -o RESULTS_DIR [--quick] [--dip DIR] [--corpus-source DIR]``.
"""

from __future__ import annotations

import importlib
from typing import Any

# Imported on first use, so that importing one module of the package (the report, the config)
# loads only what that module needs.
_EXPORTS = {
    "ArmConfig": "config", "ExperimentConfig": "config", "load_config": "config", "parse_config": "config",
    "StudyRunner": "scheduler", "plan_study": "scheduler", "run_study": "scheduler",
    "SuiteConfig": "suite", "load_any": "suite", "load_suite": "suite",
    "SuiteRunner": "suite_runner", "plan_suite": "suite_runner",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{module}"), name)
