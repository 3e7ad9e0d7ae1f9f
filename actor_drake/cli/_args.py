"""Argument types shared by the sub-commands: a value out of range is an argparse error
(one line, exit 2) before any work starts."""

from __future__ import annotations

import argparse
import math


def _number(text: str, kind):
    try:
        return kind(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be {'an integer' if kind is int else 'a number'}, got {text!r}") \
            from None


def non_negative_int(text: str) -> int:
    """Seeds and counts that may be zero."""
    value = _number(text, int)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be a non-negative integer, got {text!r}")
    return value


def positive_int(text: str) -> int:
    """Counts that must be at least one (an action budget)."""
    value = _number(text, int)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}")
    return value


def seed(text: str) -> int:
    """A random seed (NumPy's generators take non-negative integers only)."""
    value = _number(text, int)
    if value < 0:
        raise argparse.ArgumentTypeError(f"a seed must be a non-negative integer, got {text!r}")
    return value


def finite_float(text: str) -> float:
    value = _number(text, float)
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    return value


def positive_float(text: str) -> float:
    """A finite number above zero (lengths, rates)."""
    value = finite_float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text!r}")
    return value


def add_test_time_options(parser) -> None:
    """The network's test-time options (``explore.reconstruction``), as ``explore`` and
    ``evaluate`` take them (None: the setting as it is)."""
    parser.add_argument("--canonical-aspect", action=argparse.BooleanOptionalAction, default=None,
                        help="the network sees a cloud that surrounds its section turned to its principal axes "
                             "and stretched into its category's trained proportions (default: on)")
    parser.add_argument("--yaw-hypotheses", type=positive_int, default=None, metavar="K",
                        help="the network sees K turns of each cloud about z; the answer closest to the "
                             "input is kept (default 1)")
