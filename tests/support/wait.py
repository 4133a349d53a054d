"""Polling for the tests: ``until(pred, timeout)`` asks ``pred()`` until it is true or the
time is up (for threads and processes whose progress has no event to wait on)."""

from __future__ import annotations

import time
from collections.abc import Callable

__all__ = ["until"]


def until(pred: Callable[[], object], timeout: float, interval: float = 0.02) -> bool:
    """True as soon as ``pred()`` is true; False when ``timeout`` seconds pass first."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if pred():
            return True
        time.sleep(interval)
    return False
