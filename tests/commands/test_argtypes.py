"""Numeric option types: finite numbers within bounds, argparse's error otherwise."""

from __future__ import annotations

import argparse

import pytest

from poseaug_stream.commands import argtypes


@pytest.mark.parametrize("parse, text, value", [
    (argtypes.positive, "0.5", 0.5), (argtypes.non_negative, "0", 0.0), (argtypes.probability, "0.999", 0.999),
    (argtypes.positive_int, "3", 3), (argtypes.non_negative_int, "0", 0), (argtypes.port, "65535", 65535),
    (argtypes.number(-1, 1), "-1", -1.0)])
def test_accepts_values_within_bounds(parse, text, value):
    got = parse(text)
    assert got == value and type(got) is type(value)


@pytest.mark.parametrize("parse, text, message", [
    (argtypes.positive, "0", "must be > 0, got 0"),
    (argtypes.positive, "-1", "must be > 0, got -1"),
    (argtypes.positive, "nan", "must be > 0, got nan"),
    (argtypes.non_negative, "-0.1", "must be >= 0, got -0.1"),
    (argtypes.non_negative, "inf", "must be >= 0, got inf"),
    (argtypes.probability, "1", "must be in [0, 1), got 1"),
    (argtypes.positive_int, "0", "must be >= 1, got 0"),
    (argtypes.positive_int, "2.5", "expected an integer, got '2.5'"),
    (argtypes.non_negative_int, "-1", "must be >= 0, got -1"),
    (argtypes.port, "0", "must be in [1, 65535], got 0"),
    (argtypes.positive, "fast", "expected a number, got 'fast'"),
    (argtypes.number(hi=10, hi_open=True), "10", "must be < 10, got 10"),
])
def test_refuses_out_of_bounds_nan_and_garbage(parse, text, message):
    with pytest.raises(argparse.ArgumentTypeError) as exc:
        parse(text)
    assert str(exc.value) == message


def test_argparse_reports_the_option_and_exits_2(capsys):
    p = argparse.ArgumentParser(prog="x")
    p.add_argument("--speed", type=argtypes.non_negative)
    with pytest.raises(SystemExit) as exc:
        p.parse_args(["--speed", "-1"])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and err.startswith("usage: x")
    assert err.strip().splitlines()[-1] == "x: error: argument --speed: must be >= 0, got -1"


def test_bind_address_takes_ip_addresses_only():
    assert argtypes.bind_address("localhost") == "127.0.0.1"
    assert argtypes.bind_address("0.0.0.0") == "0.0.0.0" and argtypes.bind_address("::1") == "::1"
    with pytest.raises(argparse.ArgumentTypeError, match="expected an IP address to listen on"):
        argtypes.bind_address("my-laptop")
