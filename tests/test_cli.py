"""``poseaug_stream.cli``: option typos are reported by the subcommand that got them, with the
nearest option suggested; prefixes of options are refused; every option and command says what it is."""

from __future__ import annotations

import argparse

import pytest

from poseaug_stream import cli


def _fail(capsys, argv: list[str]) -> str:
    """stderr of ``poseaug ARGV``, which must exit with code 2 as argparse does."""
    with pytest.raises(SystemExit) as exc:
        cli.main(argv)
    assert exc.value.code == 2
    return capsys.readouterr().err


def test_typo_is_reported_by_the_subcommand_with_the_nearest_option(capsys):
    err = _fail(capsys, ["demo", "--secnds", "3"])
    assert err.startswith("usage: poseaug demo ")
    assert "poseaug demo: error: unrecognized arguments: --secnds 3" in err
    assert "did you mean --seconds?" in err


def test_prefix_of_an_option_is_refused_not_expanded(capsys):
    err = _fail(capsys, ["demo", "--second", "3"])
    assert "poseaug demo: error: unrecognized arguments: --second 3" in err
    assert "did you mean --seconds?" in err


def test_typo_in_a_grouped_command_uses_that_command_usage(capsys):
    err = _fail(capsys, ["bench", "physics", "--jsno"])
    assert err.startswith("usage: poseaug bench physics ")
    assert "poseaug bench physics: error: unrecognized arguments: --jsno" in err
    assert "did you mean --json?" in err


def test_option_value_form_is_matched_on_the_option_name(capsys):
    err = _fail(capsys, ["imu", "synth", "m.npz", "-o", "i.npz", "--nosie=realistic"])
    assert "poseaug imu synth: error: unrecognized arguments: --nosie=realistic" in err
    assert "did you mean --noise?" in err


def test_nothing_close_gets_no_suggestion(capsys):
    err = _fail(capsys, ["demo", "--zzzzzz"])
    assert "unrecognized arguments: --zzzzzz" in err
    assert "did you mean" not in err


def test_top_level_typo_is_reported_by_the_top_level_parser(capsys):
    err = _fail(capsys, ["--verbos", "demo"])
    assert err.startswith("usage: poseaug [-h]")
    assert "did you mean --verbose?" in err


def test_stray_positional_is_reported_by_the_subcommand(capsys):
    err = _fail(capsys, ["demo", "extra"])
    assert err.startswith("usage: poseaug demo ")
    assert "unrecognized arguments: extra" in err


def test_misspelt_command_or_choice_gets_the_nearest_choice(capsys):
    err = _fail(capsys, ["demoo"])
    assert "invalid choice: 'demoo'" in err and "(did you mean 'demo'?)" in err
    err = _fail(capsys, ["imu", "synth", "m.npz", "-o", "i.npz", "--noise", "realstic"])
    assert err.startswith("usage: poseaug imu synth ")
    assert "argument --noise: invalid choice: 'realstic'" in err and "(did you mean 'realistic'?)" in err


def test_every_parser_refuses_abbreviations():
    bad = [" ".join(path) for path, parser in _walk(cli.build_parser(), ("poseaug",)) if parser.allow_abbrev]
    assert bad == []


def test_parsers_built_outside_build_parser_also_refuse_prefixes(capsys):
    """A test harness or script that builds a parser with CommandGroups gets the same behaviour."""
    parser = cli.PoseaugArgumentParser(prog="poseaug")
    groups = cli.CommandGroups(parser.add_subparsers(dest="command", required=True))
    p = groups.group("g", "a group").add_parser("c", help="a command")
    p.add_argument("--seconds", type=float, help="duration (s)")
    assert parser.parse_args(["g", "c", "--seconds", "2"]).seconds == 2.0
    with pytest.raises(SystemExit):
        parser.parse_args(["g", "c", "--sec", "2"])
    err = capsys.readouterr().err
    assert err.startswith("usage: poseaug g c ") and "did you mean --seconds?" in err
    assert p.description == "a command"  # the one-line help doubles as the description


def _walk(parser: argparse.ArgumentParser, path: tuple[str, ...]):
    yield path, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _walk(sub, path + (name,))
