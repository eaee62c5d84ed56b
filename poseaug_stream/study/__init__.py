"""The augmentation study: does PoseAugment make TransPose better than no augmentation and Jitter?

For each arm (NoAug, Jitter, PoseAugment at 1x..4x, the no-physics and MVAE-decoder ablations)
the study builds the training set, trains TransPose on it, evaluates it on a fixed test set
(and DIP-IMU when given), repeats over seeds and writes a table and plots. A PoseAugment arm's
VAE is trained on the basic set ("self") or a pretrained motion prior ("prior"). Modules:
``config`` (the TOML file as dataclasses), ``data`` (basic/val/test sets), ``arms`` (variants
and their training sets), ``prior`` (the pretrained VAE's checks), ``runner`` (resumable
execution), ``report`` (results, table, plots, costs and the runtime estimate).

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

from poseaug_stream.study.config import ArmConfig, ExperimentConfig, load_config, parse_config
from poseaug_stream.study.runner import StudyRunner, plan_study, run_study
from poseaug_stream.study.suite import SuiteConfig, load_any, load_suite
from poseaug_stream.study.suite_runner import SuiteRunner, plan_suite

__all__ = ["ArmConfig", "ExperimentConfig", "StudyRunner", "SuiteConfig", "SuiteRunner", "load_any", "load_config",
           "load_suite", "parse_config", "plan_study", "plan_suite", "run_study"]
