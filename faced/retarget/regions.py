"""Implausible shapes: a face region that the tracker cannot have fitted well (a hand over
the mouth, crossed lids or lips, a displacement beyond anatomy) holds its last good AU
values and fades towards rest instead of publishing the shape.

Consumes per face frame the AU vector, the signed displacements of the table AUs in D_max
units (before clamping) and the frame's measures; emits the AU vector with implausible
regions replaced, and the names of the regions that were implausible.

Rules per region (``brows``, ``eyeL``, ``eyeR``, ``mouth``):

* any table AU of the region displaced by more than ``limit`` FAPUs (either sign; 2.5
  times that for the lip gap AU27 and the jaw drop AU26, which have a long range);
* eyes: the upper lid below the lower lid by more than 0.3 of the rest lid gap;
* mouth: the inner upper lip below the inner lower lip by more than 0.15 MSN;
* mouth: the tracker's own fit-quality cue, when it gives one (the dlib tracker's
  ``extra["fit_spread"]``: how far its fit of the mirrored crop, mirrored back, disagrees
  with its fit about the lips and chin, in eye-corner distances; it may come every few
  frames, and a frame without it keeps the last decision): the median over the last
  ``spread_frames`` frames, each sample weighted by the frames it stands for, above
  ``spread_limit``, and held until it falls below ``spread_release`` times that (a hand
  over the mouth; measured in docs/fidelity.md, "Round 4, mouth" and "Session 12: holds
  on clean faces").

A region that turns implausible at time t0 outputs ``last_good * max(0, 1 - (t - t0) /
hold)`` until it is plausible again.  Pure module.
"""

from __future__ import annotations

import numpy as np

from faced.retarget import action_units as au
from faced.retarget.filters import OneEuro
from faced.retarget.options import FilterOptions, RegionFilter
from faced.retarget.measures import MEASURE_INDEX as _MI

__all__ = ["REGIONS", "RegionGuard", "TrackerFilter", "region_of", "au_head_filter"]

REGIONS: tuple[str, ...] = ("brows", "eyeL", "eyeR", "mouth")


def region_of(key: str) -> str:
    """The region an AU key belongs to."""
    if key in ("AU1", "AU2L", "AU2R", "AU4L", "AU4R", "AU9L", "AU9R"):
        return "brows"
    if key in ("AU5L", "AU43L", "AU7L"):
        return "eyeL"
    if key in ("AU5R", "AU43R", "AU7R"):
        return "eyeR"
    return "mouth"


_GAPS = np.array([_MI["lidGapL"], _MI["lidGapR"], _MI["lipGap"]])
_GAP_REF = np.array([_MI["IRIS_L"], _MI["IRIS_R"], _MI["MSN"]])
_GAP_LIMIT = np.array([-0.3, -0.3, -0.15])
_AU_REGION = np.array([REGIONS.index(region_of(k)) for k in au.AU_KEYS])
_SPEC_REGION = _AU_REGION[:len(au.AU_TABLE)]


class RegionGuard:
    """Hold-and-fade of implausible regions (module doc)."""

    def __init__(self, limit: float = 3.0, hold_s: float = 0.6, spread_limit: float = 0.0,
                 spread_frames: int = 5, spread_release: float = 0.7) -> None:
        self.limit = limit
        self.hold_s = hold_s
        self.spread_limit = spread_limit
        self._spreads = np.full(max(1, spread_frames), np.nan)   # the last mouth spreads (a ring)
        self._weights = np.zeros(self._spreads.size)             # the frames each one stands for
        self._spread_at = 0
        self._unsampled = 0                                      # frames since the last sample
        self.release = spread_release   # held until the median falls below release * spread_limit
        self._spread_held = False
        self._masks = [(_AU_REGION == r) for r in range(len(REGIONS))]
        self._spec_masks = [(_SPEC_REGION == r) for r in range(len(REGIONS))]
        self._good = np.zeros(au.N_AUS)
        self._since: list[float | None] = [None] * len(REGIONS)
        long_range = np.array([k in ("AU27", "AU26") for k in au.AU_KEYS[:len(au.AU_TABLE)]])
        self._limit_scale = np.where(long_range, 2.5, 1.0)
        self._any_since = False
        self._rest_seen: np.ndarray | None = None
        self._dm_seen: np.ndarray | None = None
        self._gap_lim = np.zeros(len(_GAPS))
        self._raw_lim = np.zeros(len(au.AU_TABLE))

    def reset(self) -> None:
        self._good[:] = 0.0
        self._since = [None] * len(REGIONS)
        self._any_since = False
        self._spreads[:] = np.nan
        self._weights[:] = 0.0
        self._unsampled = 0
        self._spread_held = False

    def spread_held(self, spread: tuple[float, ...] | None) -> bool:
        """Feed the frame's fit spread (brows, eyeL, eyeR, mouth; None: none this frame, the
        last decision stands, except that a held mouth's newest sample then stands for one
        frame more) and say whether the mouth is held by it: the median of the mouth
        spreads of the last ``spread_frames`` frames, each sample weighted by the frames it
        stands for (up to the next sample; the newest 1), is above ``spread_limit``, or above
        ``spread_release * spread_limit`` while held (never when the limit is 0).  The
        weights matter because a tracker samples unevenly (dlib: one frame in 8, every
        frame while the spread is high): unweighted, a clean face's short bursts fill the
        window against samples 8 frames apart (docs/fidelity.md, "Session 12: holds on
        clean faces")."""
        if self.spread_limit <= 0:
            return False
        self._unsampled += 1
        n = self._spreads.size
        if spread is None or len(spread) < 4:      # no sample this frame (a tracker that samples
            newest = (self._spread_at - 1) % n     # every few frames): the newest sample stands
            if self._spread_held and self._weights[newest] > 0:   # for this frame too, which
                self._weights[newest] = 1 + self._unsampled       # may release a held mouth
                self._spread_held = self._window_median() > self.spread_limit * self.release
            return self._spread_held
        prev = (self._spread_at - 1) % n
        if self._weights[prev] > 0:                # the previous sample stood for the frames since
            self._weights[prev] = self._unsampled
        self._unsampled = 0
        self._spreads[self._spread_at] = spread[3]
        self._weights[self._spread_at] = 1.0
        self._spread_at = (self._spread_at + 1) % n
        med = self._window_median()
        limit = self.spread_limit * (self.release if self._spread_held else 1.0)
        self._spread_held = med > limit
        return self._spread_held

    def _window_median(self) -> float:
        """The weighted median of the samples standing for the last ``spread_frames`` frames
        (the oldest one's weight cut to what is left of the window)."""
        n = self._spreads.size
        idx = (self._spread_at - 1 - np.arange(n)) % n        # newest first
        w = self._weights[idx]
        cum = np.cumsum(w)
        return _weighted_median(self._spreads[idx], np.clip(n - (cum - w), 0.0, w))

    def frame(self, values: np.ndarray, raw: np.ndarray, d_max: np.ndarray, measures: np.ndarray,
              rest: np.ndarray, t: float, spread: tuple[float, ...] | None = None) -> tuple[np.ndarray, list[str]]:
        """One frame: ``values`` (N_AUS,) with implausible regions replaced (in place), and
        their names.  ``measures``/``rest``: the frame's measures and the rest values
        (measures.py); the limits derived from ``d_max`` and ``rest`` are prepared once per
        array given; ``spread``: the tracker's per-region fit spread (:meth:`spread_held`)."""
        held = self.spread_held(spread)
        if rest is not self._rest_seen:
            self._rest_seen = rest
            self._gap_lim = _GAP_LIMIT * rest[_GAP_REF]
        if d_max is not self._dm_seen:
            self._dm_seen = d_max
            self._raw_lim = self.limit * self._limit_scale / d_max
        crossed = measures[_GAPS] < self._gap_lim
        if not held and not crossed.any() and not (np.abs(raw) > self._raw_lim).any():
            if self._any_since:                                 # the usual frame: all plausible
                self._since = [None] * len(REGIONS)
                self._any_since = False
            self._good[:] = values
            return values, []
        bad = self.check(raw, d_max, (bool(crossed[0]), bool(crossed[1]), bool(crossed[2]) or held))
        names = self.apply(values, bad, t)
        self._any_since = any(x is not None for x in self._since)
        return values, names

    def check(self, raw: np.ndarray, d_max: np.ndarray, crossed: tuple[bool, bool, bool]) -> list[bool]:
        """Per region: implausible?  ``raw``: signed table-AU displacements in D_max units
        (``d_max`` their D_max, in FAPUs); ``crossed``: (left lids, right lids, lips) crossed."""
        over = np.abs(raw * d_max) > self.limit * self._limit_scale
        bad = [bool(over[m].any()) for m in self._spec_masks]
        bad[1] = bad[1] or crossed[0]
        bad[2] = bad[2] or crossed[1]
        bad[3] = bad[3] or crossed[2]
        return bad

    def apply(self, values: np.ndarray, bad: list[bool], t: float) -> list[str]:
        """Replace implausible regions of ``values`` in place; returns their names."""
        out = []
        for r, is_bad in enumerate(bad):
            m = self._masks[r]
            if not is_bad:
                self._since[r] = None
                self._good[m] = values[m]
                continue
            since = self._since[r]
            if since is None:
                since = self._since[r] = t
            k = 1.0 - (t - since) / self.hold_s if self.hold_s > 0 else 0.0
            values[m] = self._good[m] * min(max(k, 0.0), 1.0)
            out.append(REGIONS[r])
        return out


def _weighted_median(values: np.ndarray, weights: np.ndarray) -> float:
    """The weighted median of the finite ``values`` with positive ``weights`` (0 if none):
    the smallest value with at least half the total weight at or below it."""
    ok = np.isfinite(values) & (weights > 0)
    if not ok.any():
        return 0.0
    v, w = values[ok], weights[ok]
    order = np.argsort(v)
    cum = np.cumsum(w[order])
    return float(v[order][np.searchsorted(cum, 0.5 * cum[-1])])


def au_head_filter(f: FilterOptions, tracker: str = "") -> OneEuro:
    """One Euro over the AU vector then (yaw, pitch, roll), with each AU's region's
    parameters (brows; eyes for both eye regions; mouth; as used on ``tracker``'s points,
    FilterOptions.for_tracker) and the head's."""
    f = f.for_tracker(tracker)
    n = au.N_AUS + 3
    mc, beta, dc = np.empty(n), np.empty(n), np.empty(n)
    for i, key in enumerate(au.AU_KEYS):
        r = region_of(key)
        p: RegionFilter = f.brows if r == "brows" else f.eyes if r in ("eyeL", "eyeR") else f.mouth
        mc[i], beta[i], dc[i] = p.min_cutoff, p.beta, p.d_cutoff
    head: RegionFilter = f.head
    mc[-3:], beta[-3:], dc[-3:] = head.min_cutoff, head.beta, head.d_cutoff
    return OneEuro(n, mc, beta, dc)


class TrackerFilter:
    """:func:`au_head_filter` for each frame's tracker (``Landmarks.extra["tracker"]``): the
    filter is rebuilt (its state starts afresh) when a frame's tracker uses other settings
    than the current filter's.  ``kernel`` and ``reset`` as :class:`OneEuro`'s."""

    def __init__(self, f: FilterOptions) -> None:
        self._f = f
        self._by_name: dict[str, FilterOptions] = {"": f}
        self._used = f
        self._filter = au_head_filter(f)

    @property
    def kernel(self) -> bool:
        return self._filter.kernel

    def reset(self) -> None:
        self._filter.reset()

    def __call__(self, x: np.ndarray, t: float, finite: bool = False, tracker: object = "") -> np.ndarray:
        name = tracker if isinstance(tracker, str) else ""
        f = self._by_name.get(name)
        if f is None:
            f = self._by_name[name] = self._f.for_tracker(name)
        if f is not self._used:
            if f != self._used:
                self._filter = au_head_filter(f)
            self._used = f
        return self._filter(x, t, finite)
