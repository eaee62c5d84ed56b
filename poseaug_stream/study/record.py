"""What a study's report is made of, as one record: its config, its folder, the unit records of its
``state.json`` and the command that ran it.

:func:`~.report.write_report` takes a :class:`StudyRecord`; the scheduler hands it the state it is
writing (:meth:`~.scheduler.StudyRunner.record`), ``poseaug experiment report`` could equally read
it from the files (:meth:`StudyRecord.read`). Either way the report never sees the runner, and
importing :mod:`.report` imports no scheduler.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from poseaug_stream.study.arms import Variant, plan_variants
from poseaug_stream.study.config import ExperimentConfig
from poseaug_stream.study.state import STATE_FILE, StudyState
from poseaug_stream.utils.atomic import read_json_object

RESULTS_FILE = "results.json"


@dataclass(frozen=True)
class StudyRecord:
    """A study's results as they stand: ``units`` are ``state.json``'s records (key -> status,
    fingerprint, result, spent); ``command`` the command line that ran it (None: not recorded);
    ``dip`` the DIP-IMU folder its runs were also scored on."""

    config: ExperimentConfig
    root: Path
    units: dict[str, dict[str, Any]]
    command: str | None = None
    dip: Path | None = None

    @property
    def variants(self) -> list[Variant]:
        """Every planned variant of the config, baseline first (:func:`~.arms.plan_variants`)."""
        return plan_variants(self.config)

    def unit(self, key: str) -> dict[str, Any] | None:
        return self.units.get(key)

    @classmethod
    def of_state(cls, config: ExperimentConfig, root: str | Path, state: StudyState,
                 dip: str | Path | None = None) -> "StudyRecord":
        """The record of ``state`` (a study's live :class:`~.state.StudyState`). Its command is the
        state's, else the one an earlier ``results.json`` in ``root`` kept (a rewrite by
        ``experiment report`` keeps the run's)."""
        root = Path(root)
        command = state.command or read_json_object(root / RESULTS_FILE).get("command")
        return cls(config, root, state.units, command, None if dip is None else Path(dip))

    @classmethod
    def read(cls, config: ExperimentConfig, root: str | Path, dip: str | Path | None = None) -> "StudyRecord":
        """The record of the study in ``root`` from its files (``state.json``; an InputError naming
        it when it is unreadable or not a study's; none yet: no units)."""
        root = Path(root)
        return cls.of_state(config, root, StudyState(root / STATE_FILE), dip)
