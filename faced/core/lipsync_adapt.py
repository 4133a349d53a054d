"""Any voice: the energy analysis adapts its bands to the speaker's pitch and its
threshold to the speaker's level.

Pure module (numpy only).  :class:`VoiceAdapter` consumes the analysis windows the gate
calls voiced and emits, when they change, the ``vocal_tract`` factor and the
``threshold`` for :meth:`faced.core.lipsync.LipsyncAnalyser.set_params`:

* pitch: the median F0 of the recent voiced windows (normalised autocorrelation, 75 ..
  400 Hz) sets ``vocal_tract = clamp(1 + slope (F0 - ref_f0) / 100, lo, hi)``; a higher
  voice has a shorter vocal tract and higher formants, so the paper's bands move up
  with it (the paper's 'pitch' parameter, set by hand there);
* level: the median level of the voiced windows sets ``threshold = base + (ref_db -
  level) / 140`` within +-``max_shift`` (the paper's per-bin value is
  ``threshold + (dB + 20) / 140``, so this cancels a quieter or louder voice).
"""

from __future__ import annotations

import collections
from dataclasses import dataclass

import numpy as np

from faced.schema import opt

__all__ = ["AdaptParams", "VoiceAdapter", "estimate_f0"]


@dataclass(frozen=True)
class AdaptParams:
    """How the analysis follows the speaker (module docstring)."""

    pitch: bool = opt(True, "move the bands with the speaker's pitch")
    level: bool = opt(True, "move the threshold with the speaker's level")
    ref_f0: float = opt(100.0, "pitch (Hz) at which the vocal-tract factor is 1", min=50.0, max=400.0)
    slope: float = opt(0.2, "vocal-tract factor per 100 Hz of pitch", min=0.0, max=2.0)
    lo: float = opt(0.9, "smallest vocal-tract factor", min=0.25, max=4.0)
    hi: float = opt(1.45, "largest vocal-tract factor", min=0.25, max=4.0)
    ref_db: float = opt(-35.0, "speech level (dBFS) at which the threshold is unchanged", min=-90.0, max=0.0)
    max_shift: float = opt(0.1, "largest threshold change", min=0.0, max=1.0)
    window: int = opt(60, "voiced analyses the medians run over", min=5, max=10000)


def estimate_f0(x: np.ndarray, rate: float, fmin: float = 75.0, fmax: float = 400.0,
                min_corr: float = 0.5) -> float | None:
    """F0 (Hz) of a window by normalised autocorrelation, or None when unvoiced."""
    x = np.asarray(x, dtype=float)
    x = x - x.mean()
    n = x.size
    lo, hi = int(rate / fmax), min(n - 8, int(rate / fmin))
    if hi <= lo + 2:
        return None
    spec = np.fft.rfft(x, 2 * n)
    r = np.fft.irfft(spec * np.conj(spec))[:n]
    if r[0] <= 1e-12:
        return None
    norm = r[lo:hi + 1] / (r[0] * (n - np.arange(lo, hi + 1)) / n)
    best = float(norm.max())
    if best < min_corr:
        return None
    # the shortest period whose peak is nearly the best (avoids octave errors at 2T, 3T)
    peak = (norm[1:-1] >= norm[:-2]) & (norm[1:-1] >= norm[2:]) & (norm[1:-1] >= 0.85 * best)
    cand = np.flatnonzero(peak) + 1
    k = int(cand[0]) if cand.size else int(np.argmax(norm))
    lag = lo + k
    if 0 < k < norm.size - 1:                      # parabolic refinement
        a, b, c = norm[k - 1], norm[k], norm[k + 1]
        den = a - 2 * b + c
        if den < 0:
            lag = lag + 0.5 * (a - c) / den
    return float(rate / lag)


class VoiceAdapter:
    """See the module docstring.  ``observe(window, level_db, dt)`` for each voiced
    window (``dt``: the audio since the previous analysis, s); returns ``(vocal_tract,
    threshold)`` when either moved by more than 0.01, else None.

    The adapter samples on the audio's clock, not per analysis: a level every
    ``1/SAMPLE_HZ`` s of voiced audio, an F0 every other one and the medians every 8th
    (at the offline 60 analyses per second that is every analysis, as before), so an
    analysis per 256-sample block (188 a second at 48 kHz) adapts over the same seconds
    of speech as the offline hop and spends a third of the F0 estimates."""

    SAMPLE_HZ = 60.0

    def __init__(self, rate: float, base_threshold: float, params: AdaptParams | None = None) -> None:
        self.rate = float(rate)
        self.params = p = params or AdaptParams()
        self.base = float(base_threshold)
        self._f0: collections.deque[float] = collections.deque(maxlen=p.window)
        self._level: collections.deque[float] = collections.deque(maxlen=p.window)
        self.vocal_tract = 1.0
        self.threshold = self.base
        self.samples = 0                      # voiced samples taken (level; F0 every other)
        self._due = 0.0                       # voiced audio (s) until the next sample

    @property
    def f0(self) -> float | None:
        return float(np.median(self._f0)) if self._f0 else None

    def observe(self, window: np.ndarray, level_db: float, dt: float | None = None
                ) -> tuple[float, float] | None:
        p = self.params
        step = 1.0 / self.SAMPLE_HZ
        self._due -= step if dt is None else dt
        if self._due > 1e-9:
            return None
        self._due = max(self._due + step, 0.0)
        self.samples += 1
        self._level.append(level_db)
        if p.pitch and self.samples % 2 == 0:          # every other voiced sample is enough
            f0 = estimate_f0(window, self.rate)
            if f0 is not None:
                self._f0.append(f0)
        if self.samples % 8:                           # the medians move slowly: every 8th sample
            return None
        vt, th = self.vocal_tract, self.threshold
        if p.pitch and len(self._f0) >= 5:
            vt = min(p.hi, max(p.lo, 1.0 + p.slope * (float(np.median(self._f0)) - p.ref_f0) / 100.0))
        if p.level and len(self._level) >= 10:
            shift = (p.ref_db - float(np.median(self._level))) / 140.0
            th = self.base + min(p.max_shift, max(-p.max_shift, shift))
        if abs(vt - self.vocal_tract) > 0.01 or abs(th - self.threshold) > 0.01:
            self.vocal_tract, self.threshold = vt, th
            return vt, th
        return None
