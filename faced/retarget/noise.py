"""The noise floor of every measure.

:class:`NoiseFloor` consumes the measure vector of every face frame (measures.py) and emits a
dead zone per AU: ``k`` times the landmark jitter of each measure (robust standard deviation
of frame-to-frame changes, 1.4826 MAD / sqrt 2), in D units, so still faces at any size stay
at rest.  Points a tracker rounds to a grid (``Landmarks.extra["grid_px"]``: dlib's whole
pixels) carry the rounding's error, grid / sqrt 12, and the jitter is never taken below it:
where a point sits near a grid line it flips between two whole-pixel positions, and when
that happens on a minority of frames the median of the changes does not see it (a lid
3 px tall on a 176 x 144 face: docs/retarget.md, "Noise floors").  Two measures more are
measured the same way: the smile corners' shared part (smileL + smileR) / 2 and their one-sided
part (smileL - smileR) / 2, whose dead zones (in MSN) follow the mouth width's
(faced/retarget/smile_parts.py; their rounding floor is a corner's / sqrt 2).

Pure module: numpy only.
"""

from __future__ import annotations

import math

import numpy as np

from faced.retarget import action_units as au
from faced.retarget.measures import MEASURE_INDEX, N_MEASURES

_SL, _SR = MEASURE_INDEX["smileL"], MEASURE_INDEX["smileR"]
_N = N_MEASURES + 2                     # the measures, then the smiles' shared and one-sided parts

__all__ = ["NoiseFloor"]


_MAD = 1.4826 / math.sqrt(2.0)          # sigma of the jitter per median |frame difference|
_TYPICAL = 1.0 / _MAD                    # the median |frame difference| per sigma
_ROUNDING = 1.0 / math.sqrt(12.0)        # sigma of a rounding to a grid of step 1
_PART_GRID = np.append(np.ones(N_MEASURES), (1.0 / math.sqrt(2.0),) * 2)     # the rounding floor's share


class NoiseFloor:
    """Dead zone per table AU from the measured jitter of its measure (module doc).

    ``k``: dead zone in jitter standard deviations; ``prior_px``: the jitter assumed (in
    pixels) until ``min_samples`` frame pairs are measured; ``window``: pairs kept.
    """

    def __init__(self, k: float = 4.0, prior_px: float = 0.5, window: int = 300, min_samples: int = 15,
                 refresh: int = 10) -> None:
        self.k = k
        self.prior_px = prior_px
        self._diff = np.empty((window, _N))
        self._n = 0
        self._next = 0
        self._prev: np.ndarray | None = None
        self._rows = (np.empty(_N), np.empty(_N))
        self._flip = 0
        self._min = min_samples
        self._refresh = refresh
        self._count = 0
        self.sigma = np.full(_N, np.nan)
        self._typical = self._typical6 = self.sigma
        self._unset = True          # sigma still NaN (nothing added yet)
        self._scale = 0.0
        self._grid = 0.0            # the rounding's sigma (template units), 0 for unrounded points

    def reset_pairs(self) -> None:
        """The next frame does not follow the previous one (face lost)."""
        self._prev = None

    def add(self, m: np.ndarray, scale: float, grid_px: float = 0.0) -> None:
        """One frame's measures, the template units per input unit of that frame (pixels,
        or the frontalised shape's millimetres) and the grid the tracker rounded the
        points to, in input units (0: not rounded)."""
        self._grid = grid_px * scale * _ROUNDING
        row = self._rows[self._flip]          # (two rows in turn: the previous one is _prev)
        row[:N_MEASURES] = m
        sl, sr = m.item(_SL), m.item(_SR)
        row[N_MEASURES], row[N_MEASURES + 1] = 0.5 * (sl + sr), 0.5 * (sl - sr)
        m = row
        if self._prev is not None:
            d = np.abs(m - self._prev)
            if not d.any():             # a frozen frame (the same points again) measures no jitter
                return
            if self._n >= self._min:    # a change far beyond the jitter is motion: it counts as typical
                d = np.where(d > self._typical6, self._typical, d)
            self._diff[self._next] = d
            self._next = (self._next + 1) % len(self._diff)
            self._n = min(self._n + 1, len(self._diff))
        self._prev = m
        self._flip ^= 1
        self._count += 1
        self._scale = scale
        if self._n >= self._min and (self._count % self._refresh == 0 or self._unset):
            self.sigma = np.median(self._diff[:self._n], axis=0) * _MAD
            self._typical = self.sigma * _TYPICAL
            self._typical6 = 6.0 * self._typical
            self._unset = False
        elif self._n < self._min:
            self.sigma = np.full(_N, self.prior_px * scale)
            self._typical = self.sigma * _TYPICAL
            self._typical6 = 6.0 * self._typical
            self._unset = False

    def dead_zone(self, rest: np.ndarray) -> np.ndarray:
        """(len(AU_TABLE) + 3,) dead zones in D units for the given rest values: one per
        table AU, then the mouth width's (in MW) for the width AUs, then the smiles' shared and
        one-sided parts' (in MSN)."""
        sigma = self.sigma if np.isfinite(self.sigma[0]) else np.full(_N, self.prior_px * self._scale)
        if self._grid > 0.0:
            sigma = np.maximum(sigma, self._grid * _PART_GRID)
        j, mw, msn = MEASURE_INDEX["width"], MEASURE_INDEX["MW"], MEASURE_INDEX["MSN"]
        out: np.ndarray = self.k * np.concatenate((sigma[au.SPEC_MEASURE] / rest[au.SPEC_FAPU], (sigma[j] / rest[mw],),
                                                   sigma[N_MEASURES:] / rest[msn]))
        return out
