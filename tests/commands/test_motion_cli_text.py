"""What ``poseaug motion ...`` and ``poseaug plot motion`` say: help on every option, and an import
summary that names what retargeting matches and where its error comes from."""

from __future__ import annotations

import argparse

import numpy as np
import pytest

from poseaug_stream import cli
from poseaug_stream.body.rotations import axis_angle_to_matrix
from poseaug_stream.data.motion import MotionSequence, save_motion


def _subparser(parser: argparse.ArgumentParser, *names: str) -> argparse.ArgumentParser:
    for name in names:
        sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
        parser = sub.choices[name]
    return parser


@pytest.mark.parametrize("path", [("motion", c) for c in ("generate", "kinds", "info", "import", "export")]
                         + [("plot", "motion")])
def test_every_option_has_help(path):
    p = _subparser(cli.build_parser(), *path)
    assert (p.description or "").strip()
    missing = [a.dest for a in p._actions if not isinstance(a, argparse._HelpAction) and not (a.help or "").strip()]
    assert missing == [], f"poseaug {' '.join(path)}: no help for {missing}"


def test_help_names_units():
    gen = _subparser(cli.build_parser(), "motion", "generate")
    helps = {a.dest: a.help for a in gen._actions}
    assert "seconds" in helps["seconds"] and "Hz" in helps["fps"] and "metres" in helps["height"]
    imp = {a.dest: a.help for a in _subparser(cli.build_parser(), "motion", "import")._actions}
    assert "Hz" in imp["fps"] and "structural_deg" in imp["report_json"] and "cm" in imp["report_json"]


def test_import_summary_says_what_is_matched(tmp_path, capsys):
    t = np.arange(30)[:, None, None] / 60.0
    aa = 0.3 * np.sin(2 * np.pi * np.random.default_rng(1).uniform(0.2, 1.0, (24, 3)) * t)
    trans = np.stack([np.zeros(30), np.full(30, 1.16), np.linspace(0, 0.5, 30)], -1)
    npz, bvh = tmp_path / "clip.npz", tmp_path / "clip.bvh"
    save_motion(npz, MotionSequence(axis_angle_to_matrix(aa), trans, fps=60.0, name="clip"))
    assert cli.main(["motion", "export", str(npz), "-o", str(bvh)]) == 0
    capsys.readouterr()
    assert cli.main(["motion", "import", str(bvh), "-o", str(tmp_path / "back.npz")]) == 0
    line = capsys.readouterr().out.strip()
    assert line.count("\n") == 0
    assert "(mapping smpl; bone directions matched, lengths SMPL's: direction error mean 0.00 deg" in line
    assert "of it rig geometry (in the base pose, constant) up to 0.0 deg" in line
    assert "joints 0.0 cm from the source's on average" in line
