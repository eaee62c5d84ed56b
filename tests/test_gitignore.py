"""What the commands write by default, and where the examples of the README and docs/ write, is ignored by git:
a newcomer who follows the README does not end up with model files and recordings to commit."""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess

import pytest

from poseaug_stream import cli
from tests.conftest import REPO_ROOT

OUTPUT_OPTIONS = {"-o", "--out", "--output", "--record", "--report-json", "--stats-json", "--calibrate"}


def _ignored(paths: list[str]) -> set[str]:
    if shutil.which("git") is None or not (REPO_ROOT / ".git").exists():
        pytest.skip("not a git checkout (or git missing): nothing to ignore")
    r = subprocess.run(["git", "check-ignore", "--no-index", "--stdin"], cwd=REPO_ROOT, input="\n".join(paths),
                       capture_output=True, text=True, timeout=30)
    assert r.returncode in (0, 1), r.stderr
    return set(r.stdout.split())


def _readme_outputs() -> list[str]:
    """Output paths in the shell examples of README.md and docs/*.md."""
    docs = [REPO_ROOT / "README.md", *sorted((REPO_ROOT / "docs").glob("*.md"))]
    text = "\n".join(p.read_text(encoding="utf-8") for p in docs)
    out = []
    for block in re.findall(r"```bash\n(.*?)```", text, flags=re.S):
        words = block.split()
        for option, path in zip(words, words[1:]):
            # Committed results, other folders and placeholders are not the checkout's business.
            if option not in OUTPUT_OPTIONS or path.startswith(("-", "benchmarks/", "/", "../")) or path.isupper():
                continue
            out.append(path)
    return out


def _option(parser: argparse.ArgumentParser, *path_and_option: str) -> argparse.Action:
    *path, option = path_and_option
    for name in path:
        sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
        parser = sub.choices[name]
    return next(a for a in parser._actions if option in a.option_strings)


def test_readme_example_outputs_are_ignored():
    outputs = _readme_outputs()
    # The examples do write models, datasets, recordings and reports at the top.
    assert {"runs/tp", "data/bandai", "walk.npz", "model.onnx", "out.npz", "stats.json", "cal.json"} <= set(outputs)
    # A folder is checked through a file inside it (git matches "dir/" patterns on paths below it).
    probes = {p: (p if "." in p.rsplit("/", 1)[-1] else f"{p}/model.pt") for p in outputs}
    assert sorted(p for p, probe in probes.items() if probe not in _ignored(list(probes.values()))) == []


def test_default_outputs_of_the_commands_are_ignored():
    parser = cli.build_parser()
    demo = _option(parser, "demo", "--out").default
    calibration = _option(parser, "stream", "--calibrate").const
    probes = [f"{demo}/live_report.json", str(calibration), "out.raw"]  # --record out.npz also writes out.raw
    assert sorted(set(probes) - _ignored(probes)) == []


def test_committed_results_and_sources_are_not_ignored():
    probes = ["benchmarks/results/experiment_bandai/runs/noaug_s0/log.json", "models/transpose_online.onnx",
              "README.md", "poseaug_stream/cli.py", "docs/images/x.png"]
    assert _ignored(probes) == set()
