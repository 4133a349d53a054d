"""An acoustic lip-rounding cue, fused with the recognised visemes.

Pure module (numpy only).  Rounded vowels (oo, oh, w) lower the second formant; spread
ones (ee, ay, eh) raise it.  So the energy of 250-1500 Hz over that of 1500-3500 Hz (both
times the voice's vocal-tract factor, :mod:`faced.core.lipsync_adapt`), in dB, is high on
rounded vowels and low on spread ones (espeak-ng's voices: medians about 14 dB and
3.5 dB).  PocketSphinx often mistakes one for the other (the rounding AUC of recognised
phones alone is 0.78-0.82 for the male voices).

:func:`rounding_db` measures one window; :class:`RoundingCue` the window ending with the
newest block (live); :func:`rounding_track` every output frame of a recording.
:func:`apply_rounding` moves the recogniser's vowel weight between the spread visemes
(ih, E) and the rounded ones (ou, oh): the rounded share becomes ``(1 - weight) x the
recogniser's + weight x cue``, where ``cue = clamp((dB - spread_db) / (round_db -
spread_db))``.  Open vowels (aa), consonants and rests are left alone, so the cue never
puckers a closed or an open mouth.  It is used only for voices whose adapted vocal-tract
factor is at most ``max_vocal_tract`` (1.12): for espeak-ng's female voices (factor
~1.2) the recogniser alone rounded better (AUC 0.89-0.94 against the band ratio's
0.86-0.90; the fusion lowered them by 0.01-0.04).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from faced.core.visemes import OVR_VISEMES
from faced.schema import opt

__all__ = ["RoundParams", "RoundingCue", "apply_rounding", "rounding_db", "rounding_row", "rounding_track"]

_ROUND = np.array([OVR_VISEMES.index(v) for v in ("ou", "oh")])
_SPREAD = np.array([OVR_VISEMES.index(v) for v in ("ih", "E")])
_OU, _IH = OVR_VISEMES.index("ou"), OVR_VISEMES.index("ih")
WINDOW_S = 0.025


@dataclass(frozen=True)
class RoundParams:
    """The acoustic rounding cue (module docstring)."""

    enabled: bool = opt(True, "shift the recognised vowels between spread and rounded by the spectrum "
                        "(low over high formant-band energy)")
    weight: float = opt(0.6, "share of the acoustic cue in the rounded share of a vowel", min=0.0, max=1.0)
    spread_db: float = opt(8.0, "band ratio (dB) at and below which the cue says spread (0)",
                           min=-40.0, max=60.0)
    round_db: float = opt(20.0, "band ratio (dB) at and above which the cue says rounded (1)",
                          min=-40.0, max=60.0)
    max_vocal_tract: float = opt(1.12, "used only for voices whose adapted vocal-tract factor is at most "
                                 "this (higher voices: the recogniser rounds better than the band ratio)",
                                 min=0.5, max=3.0)

    def __post_init__(self) -> None:
        if self.round_db <= self.spread_db:
            from faced.errors import ConfigError
            raise ConfigError("rounding.round_db", self.round_db, f"a ratio > spread_db ({self.spread_db})")

    def applies(self, vocal_tract: float) -> bool:
        """Whether the cue is used for a voice with this vocal-tract factor."""
        return self.enabled and self.weight > 0.0 and vocal_tract <= self.max_vocal_tract

    def cue(self, db: np.ndarray | float) -> np.ndarray:
        out: np.ndarray = np.clip((np.asarray(db, dtype=float) - self.spread_db)
                                  / (self.round_db - self.spread_db), 0.0, 1.0)
        return out


def _bands(n: int, rate: float, vocal_tract: float) -> tuple[np.ndarray, np.ndarray]:
    f = np.fft.rfftfreq(n, 1.0 / rate)
    return ((f >= 250.0 * vocal_tract) & (f < 1500.0 * vocal_tract),
            (f >= 1500.0 * vocal_tract) & (f < 3500.0 * vocal_tract))


def rounding_db(windows: np.ndarray, rate: float, vocal_tract: float = 1.0) -> np.ndarray:
    """The band ratio (dB) of each window (rows of ``windows``, Hann-weighted, DC removed)."""
    w = np.atleast_2d(np.asarray(windows, dtype=float))
    n = w.shape[1]
    lo, hi = _bands(n, rate, vocal_tract)
    x = (w - w.mean(axis=1, keepdims=True)) * np.hanning(n)
    p = np.abs(np.fft.rfft(x, axis=1)) ** 2
    out: np.ndarray = 10.0 * np.log10((p[:, lo].sum(axis=1) + 1e-12) / (p[:, hi].sum(axis=1) + 1e-12))
    return out


def rounding_track(samples: np.ndarray, rate: float, times: np.ndarray, vocal_tract: float = 1.0
                   ) -> np.ndarray:
    """The band ratio (dB) of the window ending at each of ``times`` (s) of a recording."""
    x = np.asarray(samples, dtype=float).reshape(-1)
    n = max(8, int(round(WINDOW_S * rate)))
    ends = np.clip(np.round(np.asarray(times) * rate).astype(int), 0, x.size)
    padded = np.concatenate((np.zeros(n), x))
    idx = ends[:, None] + np.arange(n)[None, :]            # window [end - n, end) in padded indices
    return rounding_db(padded[idx], rate, vocal_tract)


class RoundingCue:
    """The band ratio of the window ending with the newest block fed (live); the same
    arithmetic as :func:`rounding_db`, with the window and the bands kept."""

    def __init__(self, rate: float) -> None:
        self.rate = float(rate)
        n = max(8, int(round(WINDOW_S * rate)))
        self._buf = np.zeros(n)
        self._hann = np.hanning(n)
        self._vt = -1.0
        self._lo = self._hi = np.zeros(0, dtype=np.intp)

    def feed(self, block: np.ndarray) -> None:
        b = np.asarray(block, dtype=float).reshape(-1)
        n = self._buf.size
        if b.size >= n:
            self._buf = b[-n:].copy()
        else:
            self._buf = np.concatenate((self._buf[b.size:], b))

    def db(self, vocal_tract: float = 1.0) -> float:
        if vocal_tract != self._vt:
            lo, hi = _bands(self._buf.size, self.rate, vocal_tract)
            self._lo, self._hi, self._vt = np.flatnonzero(lo), np.flatnonzero(hi), vocal_tract
        b = self._buf
        spec = np.fft.rfft((b - b.mean()) * self._hann)
        p = spec.real * spec.real + spec.imag * spec.imag
        return 10.0 * math.log10((float(p[self._lo].sum()) + 1e-12) / (float(p[self._hi].sum()) + 1e-12))


def apply_rounding(mix: np.ndarray, cue: np.ndarray | float, params: RoundParams | None = None) -> np.ndarray:
    """``mix`` (``(T, 15)`` or ``(15,)``) with the spread/rounded vowel weight redistributed
    by ``cue`` in [0, 1] (per row)."""
    p = params or RoundParams()
    m = np.array(mix, dtype=float, copy=True)
    if not p.enabled or p.weight <= 0.0:
        return m
    two = m.reshape(-1, m.shape[-1])
    c = np.broadcast_to(np.asarray(cue, dtype=float).reshape(-1), (two.shape[0],))
    r = two[:, _ROUND].sum(axis=1)
    s = two[:, _SPREAD].sum(axis=1)
    total = r + s
    on = total > 1e-9
    target = np.where(on, (1.0 - p.weight) * np.where(on, r / np.where(on, total, 1.0), 0.0) + p.weight * c, 0.0)
    k_r = np.where(r > 1e-9, target * total / np.where(r > 1e-9, r, 1.0), 0.0)
    k_s = np.where(s > 1e-9, (1.0 - target) * total / np.where(s > 1e-9, s, 1.0), 0.0)
    gain_r = np.where(on, k_r, 1.0)
    gain_s = np.where(on, k_s, 1.0)
    add_ou = np.where(on & (r <= 1e-9), target * total, 0.0)      # no rounded viseme yet: ou takes it
    add_ih = np.where(on & (s <= 1e-9), (1.0 - target) * total, 0.0)  # no spread one: ih takes it
    two[:, _ROUND] *= gain_r[:, None]
    two[:, _SPREAD] *= gain_s[:, None]
    two[:, _OU] += add_ou
    two[:, _IH] += add_ih
    return two.reshape(m.shape)


def rounding_row(row: np.ndarray, cue: float, params: RoundParams | None = None) -> np.ndarray:
    """:func:`apply_rounding` for one mix ``(15,)`` (the live path, once per block)."""
    p = params or RoundParams()
    if not p.enabled or p.weight <= 0.0:
        return row
    r = float(row[_ROUND].sum())
    s = float(row[_SPREAD].sum())
    total = r + s
    if total <= 1e-9:
        return row
    target = (1.0 - p.weight) * r / total + p.weight * min(1.0, max(0.0, cue))
    out = row.copy()
    if r > 1e-9:
        out[_ROUND] *= target * total / r
    else:
        out[_OU] += target * total
    if s > 1e-9:
        out[_SPREAD] *= (1.0 - target) * total / s
    else:
        out[_IH] += (1.0 - target) * total
    return out
