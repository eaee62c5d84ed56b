"""The report is made from a results record, not from the runner: reading a study's files is enough,
and importing the report imports no scheduler."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from poseaug_stream.errors import InputError
from poseaug_stream.study.config import load_config
from poseaug_stream.study.record import StudyRecord
from poseaug_stream.study.report import RESULTS_FILE, TABLE_FILE, write_report
from poseaug_stream.study.state import STATE_FILE, StudyState
from tests.study.test_report import STUDY_TOML


def test_importing_the_report_imports_no_scheduler():
    code = ("import json, sys, poseaug_stream.study.report, poseaug_stream.study.record\n"
            "print(json.dumps(sorted(m for m in sys.modules if m.startswith('poseaug_stream.study'))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    loaded = json.loads(out)
    assert "poseaug_stream.study.report" in loaded
    assert [m for m in loaded if m.rsplit(".", 1)[1] in ("scheduler", "runner", "units", "suite_runner")] == []


def _state(root, command=None):
    root.mkdir(parents=True, exist_ok=True)
    state = StudyState(root / STATE_FILE)
    state.command = command
    metrics = {"pos_cm": 10.0, "ang_deg": 20.0}
    state.update("run/noaug/s0", status="done", result={"test": metrics}, fingerprint="f")
    state.update("run/jitter/s0", status="done", result={"test": {"pos_cm": 9.0, "ang_deg": 21.0}}, fingerprint="f")
    state.update("run/jitter/s1", status="interrupted", fingerprint="f")
    return state


def test_a_record_read_from_the_files_gives_the_runners_report(tmp_path):
    from poseaug_stream.study.scheduler import StudyRunner

    (tmp_path / "study.toml").write_text(STUDY_TOML)
    config = load_config(tmp_path / "study.toml")
    live = tmp_path / "live"
    runner = StudyRunner(config, live, command="poseaug experiment run study.toml -o live")
    for key, rec in _state(tmp_path / "scratch").units.items():
        runner.state.update(key, **rec)
    from_runner = write_report(runner.record())
    record = StudyRecord.read(config, live)
    assert record.command == "poseaug experiment run study.toml -o live"
    assert [v.key for v in record.variants] == ["noaug", "jitter", "jitter-2"]
    from_files = write_report(record)
    strip = lambda r: {k: v for k, v in r.items() if k not in ("finished", "machine")}  # noqa: E731
    assert strip(from_files) == strip(from_runner)
    assert from_files["summary"]["test"]["jitter"]["rel"]["pos_cm"]["mean"] == pytest.approx(-10.0)
    assert [(m["variant"], m["seed"], m["status"]) for m in from_files["missing"]] == [
        ("noaug", 1, "not started"), ("jitter", 1, "interrupted"), ("jitter-2", 0, "not started"),
        ("jitter-2", 1, "not started")]
    assert json.loads((live / RESULTS_FILE).read_text())["command"] == "poseaug experiment run study.toml -o live"
    assert "## Not finished: 4 of 6 runs" in (live / TABLE_FILE).read_text()


def test_a_rewrite_keeps_the_command_of_an_earlier_report(tmp_path):
    (tmp_path / "study.toml").write_text(STUDY_TOML)
    config = load_config(tmp_path / "study.toml")
    root = tmp_path / "r"
    _state(root)  # a state that recorded no command
    (root / RESULTS_FILE).write_text(json.dumps({"command": "poseaug experiment run s.toml -o r"}))
    assert StudyRecord.read(config, root).command == "poseaug experiment run s.toml -o r"
    (root / RESULTS_FILE).unlink()
    assert StudyRecord.read(config, root).command is None


def test_a_record_of_a_file_that_is_no_state_is_a_clear_error(tmp_path):
    (tmp_path / "study.toml").write_text(STUDY_TOML)
    (tmp_path / "r").mkdir()
    (tmp_path / "r" / STATE_FILE).write_text(json.dumps({"format": "something else", "units": {}}))
    with pytest.raises(InputError, match="not a study state"):
        StudyRecord.read(load_config(tmp_path / "study.toml"), tmp_path / "r")
