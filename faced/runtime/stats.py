"""Small rolling statistics for status (tick lateness, durations, rates)."""

from __future__ import annotations

import threading
from collections import deque

import numpy as np


class Rolling:
    """Keeps the last ``n`` values; summary gives median, p99 and max.  ``add`` runs on
    the tick thread without a lock: a deque's append and copy are each one step under
    the GIL, so ``summary`` (on another thread) works on a copy."""

    def __init__(self, n: int) -> None:
        self._d: deque[float] = deque(maxlen=max(1, n))

    def add(self, v: float) -> None:
        self._d.append(v)

    def summary(self, scale: float = 1.0) -> dict[str, float]:
        d = self._d.copy()
        if not d:
            return {"n": 0}
        a = np.fromiter(d, dtype=float) * scale
        return {"n": int(a.size), "median": float(np.median(a)), "p99": float(np.percentile(a, 99)),
                "max": float(a.max())}


class RateLimitedLog:
    """Logs the first occurrence of each kind of problem at once, then at most one
    summary line per ``interval_s`` with how many more happened (nothing is swallowed
    silently: every occurrence is counted).  A line is cut at ``max_chars``: the values a
    sender put in it (a 15,000-character blendshape name or address) would fill the log."""

    def __init__(self, logger, interval_s: float = 10.0, max_chars: int = 600) -> None:
        self.log = logger
        self.interval = interval_s
        self.max_chars = max_chars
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
        if len(msg) > self.max_chars:
            msg = f"{msg[:self.max_chars]}... ({len(msg)} characters, cut)"
        self.log.warning("%s%s", msg, f" (and {more} more like it in the last {self.interval:g} s)" if more else "")


class Counters:
    """Named counter groups (``control``, ``osc_input``, ``engine``...), thread-safe."""

    def __init__(self, groups: tuple[str, ...] = ("control", "osc_input", "engine")) -> None:
        self._groups: dict[str, dict[str, int]] = {g: {} for g in groups}
        self._lock = threading.Lock()

    def count(self, group: str, name: str, n: int = 1) -> None:
        with self._lock:
            g = self._groups.setdefault(group, {})
            g[name] = g.get(name, 0) + n

    def snapshot(self) -> dict[str, dict[str, int]]:
        with self._lock:
            return {g: dict(c) for g, c in self._groups.items()}


class LoopStats:
    """What the tick loop measures (it alone writes; status reads): lateness of fixed
    ticks against their schedule, tick durations, missed ticks, and the frames published
    on fresh data versus on the fixed tick."""

    def __init__(self, n: int) -> None:
        self.lateness = Rolling(n)
        self.durations = Rolling(n)
        self.missed = 0
        self.fixed = 0
        self.on_data = 0
        #: fixed ticks not published because a fresh-data frame had just gone out
        self.merged = 0

    def summary(self) -> dict[str, object]:
        return {"lateness_ms": self.lateness.summary(1000.0), "duration_ms": self.durations.summary(1000.0),
                "missed": self.missed, "published": {"fixed": self.fixed, "on_data": self.on_data,
                                                     "merged": self.merged}}


__all__ = ["Counters", "LoopStats", "RateLimitedLog", "Rolling"]
