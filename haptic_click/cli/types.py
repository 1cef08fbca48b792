"""The argument types of the command line (one-line errors saying what was expected) and its error."""
from __future__ import annotations

import argparse


class CLIError(Exception):
    """A user-facing error: printed as one line, exit status 2."""


def parsed(text: str, cast: type, what: str):
    """argparse helper: ``cast(text)`` or a one-line error saying what was expected."""
    try:
        return cast(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None


def nonneg_int(text: str) -> int:
    v = parsed(text, int, "a non-negative integer")
    if v < 0:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {v}")
    return v


def pos_int(text: str) -> int:
    v = nonneg_int(text)
    if v == 0:
        raise argparse.ArgumentTypeError("expected a positive integer, got 0")
    return v


def nonneg_float(text: str) -> float:
    v = parsed(text, float, "a number >= 0")
    if not v >= 0 or v == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a finite number >= 0, got {text}")
    return v


def pos_float(text: str) -> float:
    v = nonneg_float(text)
    if v == 0:
        raise argparse.ArgumentTypeError("expected a number > 0, got 0")
    return v


def fraction(text: str) -> float:
    v = nonneg_float(text)
    if v >= 1:
        raise argparse.ArgumentTypeError(f"expected a fraction in [0, 1), got {v}")
    return v


def port(text: str) -> int:
    """argparse type: a TCP port, 1..65535."""
    v = parsed(text, int, "a port number 1..65535")
    if not 1 <= v <= 65535:
        raise argparse.ArgumentTypeError(f"expected a port number 1..65535, got {v}")
    return v


def seed_list(text: str) -> tuple[int, ...]:
    """argparse type: "0,1,2" -> (0, 1, 2), distinct non-negative integers."""
    try:
        seeds = tuple(int(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated integers, got {text!r}") from None
    if not seeds or min(seeds) < 0 or len(set(seeds)) != len(seeds):
        raise argparse.ArgumentTypeError(f"seeds must be distinct non-negative integers, got {text!r}")
    return seeds
