"""Every option of the study, VAE, augment and physics-batch commands has help text, and each command a
description (``poseaug CMD -h`` explains itself)."""

from __future__ import annotations

import argparse

import pytest

from poseaug_stream.cli import build_parser

COMMANDS = [("experiment", "run"), ("experiment", "plan"), ("experiment", "report"), ("vae", "train"),
            ("augment",), ("plot", "augment"), ("physics", "batch")]


def _subparser(path: tuple[str, ...]) -> argparse.ArgumentParser:
    parser = build_parser()
    for name in path:
        action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
        parser = action.choices[name]
    return parser


@pytest.mark.parametrize("path", COMMANDS, ids=" ".join)
def test_command_is_documented(path):
    parser = _subparser(path)
    undocumented = [a.option_strings[0] if a.option_strings else a.dest for a in parser._actions
                    if a.dest != "help" and not a.help]
    assert undocumented == []
    assert parser.description and len(parser.description) > 20
