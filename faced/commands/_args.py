"""Argument types shared by the commands: a bad value is argparse's one-line usage error
naming the option, the value and what is allowed (never a traceback or a hang later)."""

from __future__ import annotations

import argparse
import math

__all__ = ["plain_help", "positive"]


def positive(text: str) -> float:
    """A finite number > 0 (seconds, refreshes per second)."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"got {text!r}; allowed: a number > 0") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"got {text!r}; allowed: a finite number > 0")
    return v


def plain_help(doc: str | None) -> str:
    """A module docstring as ``--help`` shows it: reST's ``literal`` marks and ``::`` gone
    (faced ctl --help printed "``faced ctl``: ..." and "Forms::")."""
    text = (doc or "").replace("``", "")
    return "\n".join(line[:-2] + ":" if line.endswith("::") else line for line in text.splitlines())
