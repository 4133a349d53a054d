"""Small rolling statistics for status (tick lateness, durations, rates)."""

from __future__ import annotations

import threading
from collections import deque

import numpy as np


class Rolling:
    """Keeps the last ``n`` values; summary gives median, p99 and max."""

    def __init__(self, n: int) -> None:
        self._d: deque[float] = deque(maxlen=max(1, n))
        self._lock = threading.Lock()

    def add(self, v: float) -> None:
        with self._lock:
            self._d.append(v)

    def summary(self, scale: float = 1.0) -> dict[str, float]:
        with self._lock:
            if not self._d:
                return {"n": 0}
            a = np.fromiter(self._d, dtype=float) * scale
        return {"n": int(a.size), "median": float(np.median(a)), "p99": float(np.percentile(a, 99)),
                "max": float(a.max())}


class RateLimitedLog:
    """Logs the first occurrence of each kind of problem at once, then at most one
    summary line per ``interval_s`` with how many more happened (nothing is swallowed
    silently: every occurrence is counted)."""

    def __init__(self, logger, interval_s: float = 10.0) -> None:
        self.log = logger
        self.interval = interval_s
        self._last: dict[str, float] = {}
        self._suppressed: dict[str, int] = {}
        self._lock = threading.Lock()

    def warn(self, kind: str, msg: str, now: float) -> None:
        with self._lock:
            last = self._last.get(kind)
            if last is not None and now - last < self.interval:
                self._suppressed[kind] = self._suppressed.get(kind, 0) + 1
                return
            more = self._suppressed.pop(kind, 0)
            self._last[kind] = now
        self.log.warning("%s%s", msg, f" (and {more} more like it in the last {self.interval:g} s)" if more else "")
