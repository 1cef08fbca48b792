"""The argument types of the command line (one-line errors saying what was expected) and its error."""

from __future__ import annotations

import argparse
import math
from typing import Any


class CLIError(Exception):
    """A user-facing error: printed as one line, exit status 2."""


def parsed(text: str, cast: type, what: str):
    """argparse helper: ``cast(text)`` or a one-line error saying what was expected."""
    try:
        return cast(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None


def _checked(text: str, cast: type, what: str, ok) -> Any:
    """``cast(text)`` if ``ok`` of it, else a one-line error saying what was expected."""
    v = parsed(text, cast, what)
    if not ok(v):
        raise argparse.ArgumentTypeError(f"expected {what}, got {text}")
    return v


def nonneg_int(text: str) -> int:
    """argparse type: an integer >= 0."""
    return _checked(text, int, "a non-negative integer", lambda v: v >= 0)


def pos_int(text: str) -> int:
    """argparse type: an integer > 0."""
    return _checked(text, int, "a positive integer", lambda v: v > 0)


def nonneg_float(text: str) -> float:
    """argparse type: a finite number >= 0."""
    return _checked(text, float, "a finite number >= 0", lambda v: 0 <= v < math.inf)


def pos_float(text: str) -> float:
    """argparse type: a finite number > 0."""
    return _checked(text, float, "a finite number > 0", lambda v: 0 < v < math.inf)


def fraction(text: str) -> float:
    """argparse type: a fraction in [0, 1)."""
    return _checked(text, float, "a fraction in [0, 1)", lambda v: 0 <= v < 1)


def port(text: str) -> int:
    """argparse type: a TCP port, 1..65535."""
    return _checked(text, int, "a port number 1..65535", lambda v: 1 <= v <= 65535)


def seed_list(text: str) -> tuple[int, ...]:
    """argparse type: "0,1,2" -> (0, 1, 2), distinct non-negative integers."""
    try:
        seeds = tuple(int(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated integers, got {text!r}") from None
    if not seeds or min(seeds) < 0 or len(set(seeds)) != len(seeds):
        raise argparse.ArgumentTypeError(f"seeds must be distinct non-negative integers, got {text!r}")
    return seeds
