"""argparse ``type=`` helpers for numeric options: finite numbers within stated bounds.

A bad value becomes argparse's own error (the usage line, ``argument --speed: must be >= 0, got
-1``, exit code 2) at parse time, before anything is opened or loaded, instead of a ValueError
from deep inside a constructor. NaN and infinities are refused everywhere: ``float("nan")``
passes every ``<`` comparison as False and would slip through checks written as ``if x < 0``.
"""

from __future__ import annotations

import argparse
import ipaddress
import math
from typing import Callable


def _describe(lo: float | None, hi: float | None, lo_open: bool, hi_open: bool) -> str:
    if lo is not None and hi is not None:
        return f"in {'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
    if lo is not None:
        return f"{'>' if lo_open else '>='} {lo:g}"
    if hi is not None:
        return f"{'<' if hi_open else '<='} {hi:g}"
    return "finite"


def number(lo: float | None = None, hi: float | None = None, *, lo_open: bool = False, hi_open: bool = False,
           integer: bool = False, name: str | None = None) -> Callable[[str], float | int]:
    """A ``type=`` callable: parses an int (``integer``) or a finite float and checks the bounds
    (inclusive unless ``lo_open`` / ``hi_open``); raises :class:`argparse.ArgumentTypeError`."""
    rule = _describe(lo, hi, lo_open, hi_open)

    def parse(text: str) -> float | int:
        try:
            value: float | int = int(text, 10) if integer else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expected {'an integer' if integer else 'a number'}, got {text!r}") from None
        bad = not math.isfinite(value)
        bad = bad or (lo is not None and (value <= lo if lo_open else value < lo))
        bad = bad or (hi is not None and (value >= hi if hi_open else value > hi))
        if bad:
            raise argparse.ArgumentTypeError(f"must be {rule}, got {text}")
        return value

    parse.__name__ = name or ("integer" if integer else "number")
    return parse


#: Seconds (or a rate, a count of frames...) that must be strictly positive.
positive = number(0.0, lo_open=True, name="positive number")
#: Zero allowed (``--speed 0`` = as fast as possible, ``--wait 0`` = do not wait).
non_negative = number(0.0, name="non-negative number")
#: A probability of a per-frame or per-byte fault: 1.0 would drop or corrupt everything.
probability = number(0.0, 1.0, hi_open=True, name="probability")
positive_int = number(1, integer=True, name="positive integer")
non_negative_int = number(0, integer=True, name="non-negative integer")
#: A TCP/UDP port.
port = number(1, 65535, integer=True, name="port")


def bind_address(text: str) -> str:
    """An IP address for a server to listen on (``localhost`` -> ``127.0.0.1``); servers such as
    the rerun viewer take an address, not a host name."""
    if text == "localhost":
        return "127.0.0.1"
    try:
        return str(ipaddress.ip_address(text))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an IP address to listen on (127.0.0.1, 0.0.0.0, ::1), "
                                         f"got {text!r}") from None
