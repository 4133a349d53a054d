"""Idle motion: automatic blinks at natural random intervals, breathing and head sway.

Pure code: ``IdleAnimator.at(t)`` is a function of time (seconds, any monotonic clock)
and of the seeded random generator, so a fake clock reproduces it exactly.

Blinks (the paper falls back to automatic blinks): inter-blink intervals are drawn from a
log-normal distribution (median ``interval_median_s``, spread ``interval_sigma``), never
shorter than ``interval_min_s``; spontaneous human blinking is about 15-20 a minute with a
right-skewed interval distribution.  A blink closes fast and opens more slowly
(closing ``duration_s * 0.4``, opening ``duration_s * 0.6``, smooth-step shaped), and with
probability ``double_prob`` a second blink follows at once.  Breathing is a slow sine on
pitch; sway is a sum of three incommensurate sines per axis (smooth, never repeating
visibly).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class IdleParams:
    blink: bool = True
    interval_median_s: float = 3.5
    interval_sigma: float = 0.5
    interval_min_s: float = 0.8
    duration_s: float = 0.25
    double_prob: float = 0.1
    breathing: bool = True
    breathing_hz: float = 0.25
    breathing_deg: float = 0.6
    sway: bool = True
    sway_deg: float = 1.0
    seed: int | None = None


def _smoothstep(x: float) -> float:
    x = min(1.0, max(0.0, x))
    return x * x * (3.0 - 2.0 * x)


class IdleAnimator:
    """Consumes tick times; emits (blink weight, yaw, pitch, roll)."""

    def __init__(self, params: IdleParams, t0: float = 0.0) -> None:
        self.p = params
        self._rng = np.random.default_rng(params.seed)
        self._next_blink = t0 + self._interval()
        self._blink_start: float | None = None
        phases = self._rng.uniform(0, 2 * math.pi, size=(3, 3)).tolist()
        freqs = [[0.071, 0.113, 0.191], [0.053, 0.089, 0.157], [0.061, 0.103, 0.173]]
        # (angular frequency, phase) per axis, three incommensurate sines each
        self._waves = [[(2 * math.pi * f, p) for f, p in zip(fs, ps)] for fs, ps in zip(freqs, phases)]
        self.blinks = 0

    def _interval(self) -> float:
        p = self.p
        return max(p.interval_min_s, float(p.interval_median_s * math.exp(self._rng.normal(0.0, p.interval_sigma))))

    def _blink_weight(self, t: float) -> float:
        p = self.p
        if self._blink_start is None and t >= self._next_blink:
            self._blink_start = t
            self.blinks += 1
        if self._blink_start is None:
            return 0.0
        x = t - self._blink_start
        close, open_ = p.duration_s * 0.4, p.duration_s * 0.6
        if x < close:
            return _smoothstep(x / close)
        if x < close + open_:
            return 1.0 - _smoothstep((x - close) / open_)
        # blink finished: schedule the next one (sometimes a double blink right away)
        self._blink_start = None
        if self._rng.random() < p.double_prob:
            self._next_blink = t + 0.05
        else:
            self._next_blink = t + self._interval()
        return 0.0

    def at(self, t: float) -> tuple[float, float, float, float]:
        p = self.p
        blink = self._blink_weight(t) if p.blink else 0.0
        yaw = pitch = roll = 0.0
        if p.sway:
            sin = math.sin
            k = p.sway_deg / 3.0
            yaw, pitch, roll = (k * sum(sin(w * t + ph) for w, ph in axis) for axis in self._waves)
            pitch *= 0.5
            roll *= 0.5
        if p.breathing:
            pitch += p.breathing_deg * math.sin(2 * math.pi * p.breathing_hz * t)
        return blink, yaw, pitch, roll


__all__ = ["IdleParams", "IdleAnimator"]
