"""An acoustic lip-closure cue that does not depend on the phone recogniser.

Pure module (numpy and stdlib only).  A stop's closure (p, b) is a short drop of the
level inside speech before its burst; a nasal (m) is a murmur well below the vowels
around it.  Both are dips of the analysis window's level (dBFS) below the local peak of
the speech around them (the vowels), which PocketSphinx's phone recogniser does not need
to name: it hears about a third of espeak-ng's p/b/m as silence, a vowel (m as UW) or
another consonant.

:func:`closure_cue` consumes the energy layer's per-analysis times, levels and voice
gate and emits a cue in [0, 1] per analysis: ``clamp((peak - level - start_db) /
(full_db - start_db))`` inside open-gate speech, where ``peak`` is the highest level
within ``window_ms`` either side (live: up to the newest analysis, which the look-ahead
puts ``lookahead_ms`` after the time shown).  :func:`apply_closure` fuses it with the
recogniser's viseme mix: the lips close by ``cue x g``, where ``g`` is 1 except where the
recogniser hears a consonant whose lips are visibly apart (FF, TH, SS, CH, RR), there
``open_consonant_weight``.  The cue is not specific to p/b/m: t, d, k, g and n are dips
too, so the lips also close (partly) on those; docs/lipsync.md gives the measured
specificity.  With the cue on, :func:`coart_for` turns off the coarticulation rules that
guessed closures from the recogniser's silences.

Two more rules from the same levels: :func:`veto_factor` scales a p/b/m the recogniser
hears on a vowel's nucleus (within ``veto_db`` of the local peak) down, and
:func:`onset_closure` closes the lips over the ``onset_ms`` before voice starts after
a pause (the closure of a phrase-initial p/b is silent, so no dip shows it).
"""

from __future__ import annotations

import collections
from dataclasses import dataclass, replace

import numpy as np

from faced.core.lipsync_track import CoartParams
from faced.core.visemes import OVR_VISEMES
from faced.schema import opt

__all__ = ["ClosureParams", "PeakTracker", "apply_closure", "closure_cue", "closure_row", "coart_for", "dip_at",
           "dips_db", "onset_closure", "onset_row", "veto_factor"]

_PP = OVR_VISEMES.index("PP")
_CONS = np.zeros(len(OVR_VISEMES))
_CONS[[OVR_VISEMES.index(v) for v in ("FF", "TH", "DD", "kk", "CH", "SS", "nn", "RR")]] = 1.0
_ROUND = [OVR_VISEMES.index(v) for v in ("ou", "oh")]
_FLOOR_DB = -90.0


@dataclass(frozen=True)
class ClosureParams:
    """The acoustic closure cue (module docstring)."""

    enabled: bool = opt(True, "close the lips on level dips inside speech (stops, nasals), fused with "
                        "the recogniser's visemes")
    window_ms: float = opt(150.0, "the local speech peak is the highest level this far either side",
                           min=20.0, max=1000.0)
    start_db: float = opt(6.0, "dip below the local peak where the lips start to close", min=0.0, max=60.0)
    full_db: float = opt(16.0, "dip below the local peak where the lips are closed", min=1.0, max=80.0)
    consonant_weight: float = opt(0.5, "share of the cue where the recogniser hears a consonant other "
                                  "than p/b/m (t d k g n s f ...: it often mistakes p/b/m for one)",
                                  min=0.0, max=1.0)

    veto_db: float = opt(4.0, "a p/b/m the recogniser hears this close (dB) to the local speech peak is a "
                         "vowel nucleus, not a closure: its lip closure is scaled by dip / veto_db (0: off)",
                         min=0.0, max=40.0)
    onset_ms: float = opt(80.0, "the lips close over this long before voice starts after a pause (fully in its "
                          "second half; the closure of a p/b/m that starts a phrase is silent; 0: off; live "
                          "at most the look-ahead)", min=0.0, max=300.0)

    def __post_init__(self) -> None:
        if self.full_db <= self.start_db:
            from faced.errors import ConfigError
            raise ConfigError("closure.full_db", self.full_db, f"a dip > start_db ({self.start_db})")


def coart_for(coart: CoartParams | None, params: ClosureParams | None) -> CoartParams:
    """The coarticulation rules to use with the cue: when it is enabled it replaces the
    rules that guess closures from the recogniser's silences (``gap_closure``,
    ``edge_closure_ms``), which also closed the lips inside vowels the recogniser broke
    with a short SIL."""
    c = coart or CoartParams()
    if params is not None and not params.enabled:
        return c
    return replace(c, gap_closure=False, edge_closure_ms=0.0)


class PeakTracker:
    """The live form of the local peak: the highest voiced level from ``window_s``
    before a time up to the newest analysis (a monotonic queue: O(1) per analysis).
    ``add`` in time order; ``peak(t)`` for non-decreasing ``t``."""

    def __init__(self, window_s: float) -> None:
        self.window_s = window_s
        self._q: collections.deque[tuple[float, float]] = collections.deque()

    def add(self, t: float, level_db: float, voice: bool) -> None:
        if not voice:
            return
        v = max(level_db, _FLOOR_DB)
        q = self._q
        while q and q[-1][1] <= v:
            q.pop()
        q.append((t, v))

    def peak(self, t: float) -> float:
        q = self._q
        while q and q[0][0] < t - self.window_s:
            q.popleft()
        return q[0][1] if q else _FLOOR_DB


def dip_at(level: float, peak: float, params: ClosureParams) -> float:
    """The cue for one analysis: its level ``level`` against the local ``peak`` (dB)."""
    d = (max(peak, _FLOOR_DB) - max(level, _FLOOR_DB) - params.start_db) / (params.full_db - params.start_db)
    return min(1.0, max(0.0, d))


def dips_db(times: np.ndarray, level_db: np.ndarray, voice: np.ndarray, window_ms: float = 150.0
            ) -> np.ndarray:
    """How far (dB) each analysis (``times`` ascending, s) of a whole recording lies
    below the highest voiced level within ``window_ms`` either side: inf where the gate
    is closed."""
    t = np.asarray(times, dtype=float)
    lv = np.maximum(np.asarray(level_db, dtype=float), _FLOOR_DB)
    on = np.asarray(voice, dtype=bool)
    out = np.full(t.size, np.inf)
    w = window_ms / 1000.0
    lo = np.searchsorted(t, t - w, side="left")
    hi = np.searchsorted(t, t + w, side="right")
    speech = np.where(on, lv, _FLOOR_DB)        # the peak is taken over speech only
    for i in np.flatnonzero(on):
        out[i] = float(speech[lo[i]: hi[i]].max()) - float(lv[i])
    return out


def closure_cue(times: np.ndarray, level_db: np.ndarray, voice: np.ndarray,
                params: ClosureParams | None = None, dips: np.ndarray | None = None) -> np.ndarray:
    """The cue at each analysis (``times`` ascending, s) of a whole recording: 0 where
    the gate is closed.  ``dips``: :func:`dips_db` of the same analyses, when known."""
    p = params or ClosureParams()
    t = np.asarray(times, dtype=float)
    if not p.enabled or t.size == 0:
        return np.zeros(t.size)
    d = dips_db(t, level_db, voice, p.window_ms) if dips is None else np.asarray(dips, dtype=float)
    out: np.ndarray = np.where(np.isfinite(d), np.clip((d - p.start_db) / (p.full_db - p.start_db), 0.0, 1.0),
                               0.0)
    return out


def veto_factor(dip_db: np.ndarray | float, params: ClosureParams | None = None) -> np.ndarray:
    """How much of a recognised p/b/m to keep at a frame ``dip_db`` below the local
    speech peak: ``clamp(dip / veto_db)`` (1 outside speech, where ``dip`` is inf).  On
    espeak-ng's speech 95 % of the p/b/m lie 7 dB or more below the peak at their middle
    and 95 % of the open vowels within 3.4 dB of it: a closure the recogniser puts on a
    vowel's nucleus ("AE P" for the "a" of "meet at") is a mistake."""
    p = params or ClosureParams()
    d = np.asarray(dip_db, dtype=float)
    if p.veto_db <= 0.0:
        return np.ones(d.shape)
    out: np.ndarray = np.where(np.isfinite(d), np.clip(d / p.veto_db, 0.0, 1.0), 1.0)
    return out


def onset_closure(times: np.ndarray, voice: np.ndarray, params: ClosureParams | None = None) -> np.ndarray:
    """``(T,)`` in [0, 1]: the lips closing before each start of ``voice`` (a rising
    edge; ``times`` ascending, s): 1 within ``onset_ms / 2`` before it, falling linearly
    to 0 at ``onset_ms``; 0 elsewhere (and while the voice is on)."""
    p = params or ClosureParams()
    t = np.asarray(times, dtype=float)
    v = np.asarray(voice, dtype=bool)
    out = np.zeros(t.size)
    if not p.enabled or p.onset_ms <= 0.0 or t.size < 2:
        return out
    on = np.flatnonzero(v[1:] & ~v[:-1]) + 1
    w = p.onset_ms / 1000.0
    for i in on:
        lo = int(np.searchsorted(t, t[i] - w, side="left"))
        seg = np.arange(lo, i)
        seg = seg[~v[seg]]
        out[seg] = np.maximum(out[seg], np.clip(2.0 * (1.0 - (t[i] - t[seg]) / w), 0.0, 1.0))
    return out


def onset_row(row: np.ndarray, gain: float, onset: float) -> np.ndarray:
    """The gated mix ``row`` (``(15,)``, already x ``gain``) with the onset closure
    ``onset`` (:func:`onset_closure`) where the gate's ``gain`` is down: ``PP += (1 -
    gain) x onset``."""
    if onset <= 0.0 or gain >= 1.0:
        return row
    out = row.copy()
    out[_PP] = min(1.0, out[_PP] + (1.0 - gain) * onset)
    return out


def apply_closure(mix: np.ndarray, cue: np.ndarray, params: ClosureParams | None = None,
                  dips: np.ndarray | None = None) -> np.ndarray:
    """The viseme ``mix`` ``(T, 15)`` with the lips closed (PP) to at least ``cue``
    ``(T,)``, scaled where the recogniser hears another consonant; the other visemes
    shrink to make room, except the rounding (ou, oh), which carries through a closure
    (the "m" of "moon").  With ``dips`` (:func:`dips_db`) the recogniser's own PP is
    first scaled by :func:`veto_factor` (the share taken goes to rest)."""
    p = params or ClosureParams()
    m = np.array(mix, dtype=float, copy=True)
    if not p.enabled:
        return m
    if dips is not None and p.veto_db > 0.0:
        m[:, _PP] *= veto_factor(dips, p)
    cons_share = m @ _CONS
    target = np.asarray(cue, dtype=float) * (1.0 - (1.0 - p.consonant_weight) * cons_share)
    pp = m[:, _PP]
    # m (1 - c) + c PP-only reaches PP = max(pp, target)
    c = np.where(target > pp, (target - pp) / np.maximum(1e-9, 1.0 - pp), 0.0)
    keep = m[:, _ROUND].copy()                     # rounding carries through a closure ("m" in "moon")
    m *= (1.0 - c)[:, None]
    m[:, _PP] += c
    m[:, _ROUND] = keep
    return m


def closure_row(row: np.ndarray, cue: float, params: ClosureParams | None = None,
                dip: float = float("inf")) -> np.ndarray:
    """:func:`apply_closure` for one mix ``(15,)`` (the live path, once per block)."""
    p = params or ClosureParams()
    if not p.enabled:
        return row
    if p.veto_db > 0.0 and dip < p.veto_db and row[_PP] > 0.0:
        row = row.copy()
        row[_PP] *= max(0.0, dip) / p.veto_db
    if cue <= 0.0:
        return row
    target = cue * (1.0 - (1.0 - p.consonant_weight) * float(row @ _CONS))
    pp = float(row[_PP])
    if target <= pp:
        return row
    c = (target - pp) / max(1e-9, 1.0 - pp)
    keep = row[_ROUND].copy()
    out = row * (1.0 - c)
    out[_PP] += c
    out[_ROUND] = keep
    return out
