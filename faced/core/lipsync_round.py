"""An acoustic lip-rounding cue, fused with the recognised visemes.

Pure module (numpy only).  Rounded vowels (oo, oh, w) lower the second formant; spread
ones (ee, ay, eh) raise it.  :func:`rounding_hz` measures where a window's spectrum sits:
the centroid of its level spectrum (dB above the window's weakest bin) over 250-3500 Hz,
both limits and the result scaled by the speaker's vocal-tract factor
(:mod:`faced.core.lipsync_adapt`), so every voice lands on one scale (espeak-ng's en-us,
m3 and f3 on two texts: medians about 1750-1780 Hz on rounded vowels, 1920-2140 Hz on
spread ones).  On the benchmark's phonemes this separates rounded from spread better
than the old band ratio (energy 250-1500 Hz over 1500-3500 Hz, in dB; AUC 0.89-0.96
against 0.86-0.96, and it no longer fails for the female voices), and better than
PocketSphinx's phones alone (0.85 for en-us), which often take one for the other.
:func:`formant_f2` measures the second formant itself (linear prediction of the same
spectrum's band below 4 kHz), which separates them better still on clean speech (AUC
1.00 for espeak-ng's male voices) but worse in white noise; the cue mixes the two.

:func:`rounding_hz` and :func:`formant_f2` measure windows; :class:`RoundingCue` the
window ending with the newest block (live); :func:`rounding_track` and
:func:`formant_track` every output frame of a recording.  ``cue = (1 - s) x
clamp((spread_hz - hz) / (spread_hz - round_hz)) + s x clamp((f2_spread_hz - f2) /
(f2_spread_hz - f2_round_hz))``, ``s = formant_share`` (the centroid alone where F2 is
NaN).  :func:`apply_rounding`
moves the recogniser's vowel weight between the spread visemes (ih, E) and the rounded
ones (ou, oh): the rounded share becomes ``(1 - w) x the recogniser's + w x cue``, with
``w = weight x (1 - certainty x (1 - |2 cue - 1|))``: a cue near its middle (a vowel
between the two) trusts the recogniser more.  Open vowels (aa), consonants and rests are
left alone, so the cue never puckers a closed or an open mouth.
"""

from __future__ import annotations

import cmath
import math
from dataclasses import dataclass

import numpy as np

from faced.core.visemes import OVR_VISEMES
from faced.schema import opt

__all__ = ["RoundParams", "RoundingCue", "apply_rounding", "formant_f2", "formant_track", "nucleus_rounding",
           "nucleus_row", "rounding_hz", "rounding_row", "rounding_track"]

_ROUND = np.array([OVR_VISEMES.index(v) for v in ("ou", "oh")])
_SPREAD = np.array([OVR_VISEMES.index(v) for v in ("ih", "E")])
_OU, _IH = OVR_VISEMES.index("ou"), OVR_VISEMES.index("ih")
_KEEP = np.zeros(len(OVR_VISEMES), dtype=bool)             # vowels and the lip closure: never taken
_KEEP[[OVR_VISEMES.index(v) for v in ("ou", "oh", "ih", "E", "aa", "PP")]] = True
WINDOW_S = 0.025
LOW_HZ, HIGH_HZ = 250.0, 3500.0
F2_BAND_HZ, F2_ORDER, F2_MAX_BW_HZ = 4000.0, 10, 600.0


@dataclass(frozen=True)
class RoundParams:
    """The acoustic rounding cue (module docstring)."""

    enabled: bool = opt(True, "shift the recognised vowels between spread and rounded by the spectrum "
                        "(its centroid over 250-3500 Hz: low on rounded vowels)")
    weight: float = opt(0.6, "share of the acoustic cue in the rounded share of a vowel", min=0.0, max=1.0)
    certainty: float = opt(0.5, "how much a cue near its middle defers to the recogniser (0: the weight "
                           "always; 1: no weight at the middle)", min=0.0, max=1.0)
    spread_hz: float = opt(1950.0, "spectral centroid (Hz, scaled to the voice) at and above which the "
                           "cue says spread (0)", min=500.0, max=4000.0)
    round_hz: float = opt(1750.0, "spectral centroid (Hz, scaled to the voice) at and below which the "
                          "cue says rounded (1)", min=500.0, max=4000.0)
    nucleus_weight: float = opt(1.0, "where the recogniser hears no vowel (a rest, l, n, t ...) but the voice "
                                "is as loud as the speech around it (a vowel it missed), the clearly rounded "
                                "part of the cue puckers the lips by this much", min=0.0, max=1.0)
    nucleus_db: float = opt(6.0, "a frame this far (dB) below the loudest speech within 150 ms is no "
                            "vowel nucleus (linear in between)", min=0.5, max=40.0)
    formant_share: float = opt(0.7, "share of the second formant (F2, linear prediction below 4 kHz) in the "
                               "cue; the rest is the centroid's (0: the centroid alone)", min=0.0, max=1.0)
    f2_spread_hz: float = opt(1600.0, "F2 (Hz, scaled to the voice) at and above which the formant says spread",
                              min=300.0, max=4000.0)
    f2_round_hz: float = opt(1200.0, "F2 (Hz, scaled to the voice) at and below which the formant says rounded",
                             min=300.0, max=4000.0)
    max_vocal_tract: float = opt(3.0, "used only for voices whose adapted vocal-tract factor is at most "
                                 "this (3: every voice)", min=0.5, max=3.0)

    def __post_init__(self) -> None:
        if self.round_hz >= self.spread_hz:
            from faced.errors import ConfigError
            raise ConfigError("rounding.round_hz", self.round_hz, f"a centroid < spread_hz ({self.spread_hz})")
        if self.f2_round_hz >= self.f2_spread_hz:
            from faced.errors import ConfigError
            raise ConfigError("rounding.f2_round_hz", self.f2_round_hz,
                              f"an F2 < f2_spread_hz ({self.f2_spread_hz})")

    def applies(self, vocal_tract: float) -> bool:
        """Whether the cue is used for a voice with this vocal-tract factor."""
        return self.enabled and self.weight > 0.0 and vocal_tract <= self.max_vocal_tract

    def cue(self, hz: np.ndarray | float, f2: np.ndarray | float | None = None) -> np.ndarray:
        """The cue (0 spread .. 1 rounded) of centroids ``hz`` and, when given, second
        formants ``f2`` (NaN where none was found: the centroid alone there)."""
        out: np.ndarray = np.clip((self.spread_hz - np.asarray(hz, dtype=float))
                                  / (self.spread_hz - self.round_hz), 0.0, 1.0)
        if f2 is None or self.formant_share <= 0.0:
            return out
        f = np.asarray(f2, dtype=float)
        c2 = np.clip((self.f2_spread_hz - f) / (self.f2_spread_hz - self.f2_round_hz), 0.0, 1.0)
        s = self.formant_share
        mixed: np.ndarray = np.where(np.isfinite(f), (1.0 - s) * out + s * np.nan_to_num(c2), out)
        return mixed

    def cue1(self, hz: float, f2: float | None = None) -> float:
        """:meth:`cue` of one value, without numpy (the live path)."""
        c = min(1.0, max(0.0, (self.spread_hz - hz) / (self.spread_hz - self.round_hz)))
        if f2 is None or self.formant_share <= 0.0 or f2 != f2:          # f2 != f2: NaN
            return c
        c2 = min(1.0, max(0.0, (self.f2_spread_hz - f2) / (self.f2_spread_hz - self.f2_round_hz)))
        return (1.0 - self.formant_share) * c + self.formant_share * c2

    def share(self, cue: np.ndarray | float) -> np.ndarray:
        """The cue's share ``w`` in the rounded share (module docstring)."""
        c = np.asarray(cue, dtype=float)
        out: np.ndarray = self.weight * (1.0 - self.certainty * (1.0 - np.abs(2.0 * c - 1.0)))
        return out

    def share1(self, cue: float) -> float:
        """:meth:`share` of one cue, without numpy (the live path)."""
        return self.weight * (1.0 - self.certainty * (1.0 - abs(2.0 * cue - 1.0)))


def _band(n: int, rate: float, vocal_tract: float) -> tuple[np.ndarray, np.ndarray]:
    f = np.fft.rfftfreq(n, 1.0 / rate)
    sel = np.flatnonzero((f >= LOW_HZ * vocal_tract) & (f < HIGH_HZ * vocal_tract))
    return sel, f[sel] / vocal_tract


def rounding_hz(windows: np.ndarray, rate: float, vocal_tract: float = 1.0) -> np.ndarray:
    """The spectral centroid (Hz / vocal-tract factor) of each window (rows of
    ``windows``, Hann-weighted, DC removed): the mean of the frequencies weighted by the
    level spectrum in dB above the window's weakest bin.  A silent window gives the
    middle of the band (no evidence either way)."""
    w = np.atleast_2d(np.asarray(windows, dtype=float))
    n = w.shape[1]
    sel, f = _band(n, rate, vocal_tract)
    x = (w - w.mean(axis=1, keepdims=True)) * np.hanning(n)
    spec = np.fft.rfft(x, axis=1)[:, sel]
    lv = np.log10(spec.real ** 2 + spec.imag ** 2 + 1e-20)
    lv -= lv.min(axis=1, keepdims=True)
    tot = lv.sum(axis=1)
    out: np.ndarray = np.where(tot > 1e-9, (lv @ f) / np.where(tot > 1e-9, tot, 1.0), 0.5 * (f[0] + f[-1]))
    return out


def rounding_track(samples: np.ndarray, rate: float, times: np.ndarray, vocal_tract: float = 1.0
                   ) -> np.ndarray:
    """:func:`rounding_hz` of the window ending at each of ``times`` (s) of a recording."""
    return rounding_hz(_windows(samples, rate, times), rate, vocal_tract)


def _windows(samples: np.ndarray, rate: float, times: np.ndarray) -> np.ndarray:
    """The ``WINDOW_S`` windows ending at ``times`` (s), zeros before the start."""
    x = np.asarray(samples, dtype=float).reshape(-1)
    n = max(8, int(round(WINDOW_S * rate)))
    ends = np.clip(np.round(np.asarray(times) * rate).astype(int), 0, x.size)
    padded = np.concatenate((np.zeros(n), x))
    idx = ends[:, None] + np.arange(n)[None, :]            # window [end - n, end) in padded indices
    out: np.ndarray = padded[idx]
    return out


def _lpc(r: np.ndarray, order: int) -> np.ndarray:
    """Linear-prediction polynomials ``(T, order + 1)`` (``a[:, 0] = 1``) of the
    autocorrelations ``r`` ``(T, >= order + 1)`` (Levinson-Durbin, all rows at once)."""
    t = r.shape[0]
    a = np.zeros((t, order + 1))
    a[:, 0] = 1.0
    e = r[:, 0] * 1.0001 + 1e-30
    for i in range(1, order + 1):
        acc = r[:, i] + np.einsum("tj,tj->t", a[:, 1:i], r[:, i - 1: 0: -1]) if i > 1 else r[:, 1].copy()
        k = -acc / e
        prev = a[:, 1:i].copy()
        a[:, 1:i] = prev + k[:, None] * prev[:, ::-1]
        a[:, i] = k
        e = np.maximum(e * (1.0 - k * k), 1e-30)
    return a


def _f2_band(n: int, rate: float, vocal_tract: float) -> tuple[int, float, np.ndarray]:
    """For an ``n``-point spectrum: the last bin of the band below 4 kHz x the factor,
    the band-limited signal's rate and the pre-emphasis (0.97) as a power weighting."""
    k = min(n // 2, max(F2_ORDER + 2, int(F2_BAND_HZ * vocal_tract / rate * n)))
    pre = 1.0 + 0.97 ** 2 - 2.0 * 0.97 * np.cos(2.0 * np.pi * np.arange(k + 1) / n)
    return k, 2.0 * k * rate / n, pre


def formant_f2(windows: np.ndarray, rate: float, vocal_tract: float = 1.0) -> np.ndarray:
    """The second formant (Hz / vocal-tract factor) of each window (rows of
    ``windows``): linear prediction (order 10) of the band below 4 kHz x the factor,
    from the same Hann-windowed spectrum as :func:`rounding_hz` (the autocorrelation of
    its band-limited power spectrum, pre-emphasised by 0.97, which keeps white noise
    above the formants out), F2 the second lowest resonance above 200 Hz x the factor
    with a bandwidth under 600 Hz.  NaN where there is none (silence, noise)."""
    w = np.atleast_2d(np.asarray(windows, dtype=float))
    n = w.shape[1]
    spec = np.fft.rfft((w - w.mean(axis=1, keepdims=True)) * np.hanning(n), axis=1)
    return _f2_of_spectra(spec, n, rate, vocal_tract)


def _f2_of_spectra(spec: np.ndarray, n: int, rate: float, vocal_tract: float) -> np.ndarray:
    k, rate2, pre = _f2_band(n, rate, vocal_tract)
    s = spec[:, : k + 1]
    # the wrap-around of an n-point spectrum's autocorrelation lies far beyond the 10 lags used
    r = np.fft.irfft((s.real ** 2 + s.imag ** 2) * pre, axis=1)[:, : F2_ORDER + 1]
    ok = r[:, 0] > 1e-12
    out = np.full(s.shape[0], np.nan)
    if not ok.any():
        return out
    a = _lpc(r[ok], F2_ORDER)
    comp = np.zeros((a.shape[0], F2_ORDER, F2_ORDER))
    comp[:, 0, :] = -a[:, 1:]
    comp[:, np.arange(1, F2_ORDER), np.arange(F2_ORDER - 1)] = 1.0
    out[ok] = _pick_f2(np.linalg.eigvals(comp), rate2, vocal_tract)
    return out


def _pick_f2(z: np.ndarray, rate2: float, vocal_tract: float) -> np.ndarray:
    """F2 (Hz / factor, NaN: none) of each row of LPC roots ``z`` at rate ``rate2``."""
    mag = np.maximum(np.abs(z), 1e-12)
    f = np.angle(z) * rate2 / (2.0 * np.pi)
    bw = -np.log(mag) * rate2 / np.pi
    valid = (z.imag > 0) & (bw < F2_MAX_BW_HZ) & (f > 200.0 * vocal_tract) & (mag < 1.0)
    f = np.sort(np.where(valid, f, np.inf), axis=1)
    f2 = f[:, 1] if f.shape[1] > 1 else np.full(f.shape[0], np.inf)
    out: np.ndarray = np.where(np.isfinite(f2), f2 / vocal_tract, np.nan)
    return out


def formant_track(samples: np.ndarray, rate: float, times: np.ndarray, vocal_tract: float = 1.0
                  ) -> np.ndarray:
    """:func:`formant_f2` of the window ending at each of ``times`` (s) of a recording
    (the windows of :func:`rounding_track`)."""
    return formant_f2(_windows(samples, rate, times), rate, vocal_tract)


class RoundingCue:
    """:func:`rounding_hz` of the window ending with the newest block fed (live), with
    the window (a ring) and the band kept."""

    def __init__(self, rate: float) -> None:
        self.rate = float(rate)
        n = max(8, int(round(WINDOW_S * rate)))
        self._buf = np.zeros(2 * n)                 # two copies: the window is one slice
        self._n, self._pos = n, 0
        self._hann = np.hanning(n)
        self._vt = -1.0
        self._sel = np.zeros(0, dtype=np.intp)
        self._f = np.zeros(0)
        self._k, self._rate2, self._pre = 0, 0.0, np.zeros(0)
        self._comp = np.eye(F2_ORDER, k=-1)

    def feed(self, block: np.ndarray) -> None:
        b = np.asarray(block, dtype=float).reshape(-1)
        n = self._n
        if b.size >= n:
            b = b[-n:]
        k = b.size
        first = min(k, n - self._pos)
        p = self._pos
        self._buf[p: p + first] = b[:first]
        self._buf[p + n: p + n + first] = b[:first]
        if k > first:
            self._buf[: k - first] = b[first:]
            self._buf[n: n + k - first] = b[first:]
        self._pos = (p + k) % n

    def window(self) -> np.ndarray:
        """The newest ``WINDOW_S`` of audio fed (zeros before the first)."""
        return self._buf[self._pos: self._pos + self._n]

    def hz(self, vocal_tract: float = 1.0) -> float:
        """:func:`rounding_hz` of the newest window."""
        return self.measure(vocal_tract, False)[0]

    def f2(self, vocal_tract: float = 1.0) -> float:
        """:func:`formant_f2` of the newest window (NaN: none found)."""
        return self.measure(vocal_tract, True)[1]

    def measure(self, vocal_tract: float = 1.0, formant: bool = True) -> tuple[float, float]:
        """(:meth:`hz`, :meth:`f2`) of the newest window from one FFT (``formant``
        False: F2 not computed, NaN), with the window, the bands and the recursion for
        one row kept."""
        if vocal_tract != self._vt:
            self._sel, self._f = _band(self._n, self.rate, vocal_tract)
            self._k, self._rate2, self._pre = _f2_band(self._n, self.rate, vocal_tract)
            self._vt = vocal_tract
        b = self.window()
        full = np.fft.rfft((b - b.mean()) * self._hann)
        spec = full[self._sel]
        lv = np.log10(spec.real * spec.real + spec.imag * spec.imag + 1e-20)
        lv -= lv.min()
        tot = float(lv.sum())
        hz = float(lv @ self._f) / tot if tot > 1e-9 else 0.5 * float(self._f[0] + self._f[-1])
        if not formant:
            return hz, float("nan")
        s = full[: self._k + 1]
        r = np.fft.irfft((s.real * s.real + s.imag * s.imag) * self._pre)[: F2_ORDER + 1].tolist()
        if r[0] <= 1e-12:
            return hz, float("nan")
        a = [1.0] + [0.0] * F2_ORDER                         # Levinson-Durbin on floats
        e = r[0] * 1.0001 + 1e-30
        for i in range(1, F2_ORDER + 1):
            k = -(r[i] + sum(a[j] * r[i - j] for j in range(1, i))) / e
            a[1:i] = [a[j] + k * a[i - j] for j in range(1, i)]
            a[i] = k
            e = max(e * (1.0 - k * k), 1e-30)
        comp = self._comp
        comp[0, :] = a[1:]
        np.negative(comp[0], out=comp[0])
        # the roots' resonances (as _pick_f2, on floats: ten roots)
        r2, lo = self._rate2, 200.0 * vocal_tract
        found = sorted(f for f, bw in ((cmath.phase(z) * r2 / (2.0 * math.pi), -math.log(max(abs(z), 1e-12)) * r2
                                       / math.pi) for z in np.linalg.eigvals(comp).tolist()
                                      if z.imag > 0 and abs(z) < 1.0) if bw < F2_MAX_BW_HZ and f > lo)
        return hz, found[1] / vocal_tract if len(found) > 1 else float("nan")


def apply_rounding(mix: np.ndarray, cue: np.ndarray | float, params: RoundParams | None = None) -> np.ndarray:
    """``mix`` (``(T, 15)`` or ``(15,)``) with the spread/rounded vowel weight redistributed
    by ``cue`` in [0, 1] (per row)."""
    p = params or RoundParams()
    m = np.array(mix, dtype=float, copy=True)
    if not p.enabled or p.weight <= 0.0:
        return m
    two = m.reshape(-1, m.shape[-1])
    c = np.broadcast_to(np.asarray(cue, dtype=float).reshape(-1), (two.shape[0],))
    w = np.asarray(p.share(c), dtype=float)
    r = two[:, _ROUND].sum(axis=1)
    s = two[:, _SPREAD].sum(axis=1)
    total = r + s
    on = total > 1e-9
    target = np.where(on, (1.0 - w) * np.where(on, r / np.where(on, total, 1.0), 0.0) + w * c, 0.0)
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
    c = min(1.0, max(0.0, cue))
    w = p.share1(c)
    target = (1.0 - w) * r / total + w * c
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


def _nucleus_amount(cue: np.ndarray | float, dip_db: np.ndarray | float, p: RoundParams) -> np.ndarray:
    strong = np.clip(2.0 * np.asarray(cue, dtype=float) - 1.0, 0.0, 1.0)
    nucleus = np.clip(1.0 - np.asarray(dip_db, dtype=float) / p.nucleus_db, 0.0, 1.0)
    out: np.ndarray = p.nucleus_weight * strong * nucleus
    return out


def nucleus_rounding(mix: np.ndarray, cue: np.ndarray | float, dip_db: np.ndarray | float,
                     params: RoundParams | None = None) -> np.ndarray:
    """A vowel the recogniser missed: where ``dip_db`` (the frame's level below the local
    speech peak, :func:`faced.core.lipsync_closure.dips_db`; inf outside speech) is
    small and ``cue`` clearly rounded (above 0.5), the share of ``mix`` ``(T, 15)`` that
    is neither a vowel nor the lip closure (a rest, l, n, t ...) moves to ``ou`` by
    ``nucleus_weight x (2 cue - 1) x (1 - dip / nucleus_db)``.  Vowels and PP are kept."""
    p = params or RoundParams()
    m = np.array(mix, dtype=float, copy=True)
    if not p.enabled or p.nucleus_weight <= 0.0:
        return m
    two = m.reshape(-1, m.shape[-1])
    k = np.broadcast_to(_nucleus_amount(cue, dip_db, p).reshape(-1), (two.shape[0],))
    avail = np.maximum(0.0, 1.0 - two[:, _KEEP].sum(axis=1))     # consonants and the rest
    two[:, ~_KEEP] *= (1.0 - k)[:, None]
    two[:, _OU] += k * avail
    return two.reshape(m.shape)


def nucleus_row(row: np.ndarray, cue: float, dip_db: float, params: RoundParams | None = None) -> np.ndarray:
    """:func:`nucleus_rounding` for one mix ``(15,)`` (the live path)."""
    p = params or RoundParams()
    if not p.enabled or p.nucleus_weight <= 0.0 or cue <= 0.5 or dip_db >= p.nucleus_db:
        return row
    k = p.nucleus_weight * min(1.0, 2.0 * cue - 1.0) * (1.0 - max(0.0, dip_db) / p.nucleus_db)
    avail = max(0.0, 1.0 - float(row[_KEEP].sum()))
    out = row.copy()
    out[~_KEEP] *= 1.0 - k
    out[_OU] += k * avail
    return out
