"""Every command of ``poseaug`` has a description and every option a help text (``--help`` is
the first thing a newcomer reads)."""

from __future__ import annotations

import argparse

from poseaug_stream import cli
from tests.test_cli import _walk


def _undocumented(parser: argparse.ArgumentParser) -> list[str]:
    missing = []
    for path, p in _walk(parser, ("poseaug",)):
        if not (p.description or "").strip():
            missing.append(f"{' '.join(path)}: no description")
        for action in p._actions:
            if isinstance(action, (argparse._HelpAction, argparse._SubParsersAction)):
                continue
            if not (action.help or "").strip() or action.help == argparse.SUPPRESS:
                name = "/".join(action.option_strings) or action.dest
                missing.append(f"{' '.join(path)} {name}: no help")
    return missing


def test_audit_catches_an_option_without_help():
    parser = cli.PoseaugArgumentParser(prog="poseaug", description="top")
    subparsers = parser.add_subparsers(dest="command", required=True)
    p = cli.CommandGroups(subparsers).command("x", "does x")
    p.add_argument("--seed", type=int)
    p.add_argument("--frames", type=int, help="frames to run")
    subparsers.add_parser("bare")
    assert _undocumented(parser) == ["poseaug x --seed: no help", "poseaug bare: no description"]


def test_every_option_and_command_of_poseaug_is_documented():
    missing = _undocumented(cli.build_parser())
    assert missing == [], "\n".join(missing)


def test_building_the_parser_imports_no_heavy_package():
    """``poseaug --help`` and every usage error build the whole parser: registering the commands
    must not import the numerical stack (issue 18: --help went from ~0.55 s to ~0.18 s)."""
    import subprocess
    import sys

    heavy = ("torch", "scipy", "onnxruntime", "matplotlib", "numpy", "pinocchio", "proxsuite", "serial")
    code = ("import sys; from poseaug_stream.cli import build_parser; build_parser(); "
            f"print(','.join(m for m in {heavy!r} if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True)
    assert out.stdout.strip() == ""
