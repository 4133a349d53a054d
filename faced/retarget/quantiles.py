"""Quantiles of a rest window whose samples stand for different lengths of time.

The adaptive rest (baseline.py) keeps every frame while its window fills its first quarter
and one frame in ``every`` after that, so a sample of the start stands for one frame and a
later one for ``every``.  Counted as equals, the first seconds weigh ``every`` times more
than what came after them: a person who starts the daemon frowning for 6 s had that frown
as the brows' rest for 16 s after relaxing (docs/fidelity.md, "Session 17, the lead").
:func:`frame_weighted` takes each sample at the frames it stands for.

Pure module: numpy only.
"""

from __future__ import annotations

import numpy as np

__all__ = ["frame_weighted", "nearest_rank"]


def frame_weighted(values: np.ndarray, frames: np.ndarray, q: np.ndarray,
                   sorted_values: np.ndarray | None = None) -> np.ndarray:
    """Per column j of ``values`` (n, k), its ``q[j]`` quantile when sample i stands for
    ``frames[i]`` (> 0) frames: the sample whose middle frame, in sorted order, is nearest to
    the ``q[j]`` point between the first sample's middle and the last's (k,).  With equal
    ``frames`` this is the nearest-rank quantile the window uses elsewhere,
    ``sorted(values[:, j])[int(q[j] (n - 1) + 0.5)]``, but for float rounding at a half rank
    (n = 91, q = 0.35: 32, not 31).  ``sorted_values``: ``values`` sorted per column, if the caller has them;
    with equal ``frames`` the rank is then taken from them, with no sort."""
    n, k = values.shape
    cols = np.arange(k)
    if sorted_values is not None and frames.min() == frames.max():     # every sample's middle is the same
        mid = np.cumsum(frames)
        mid -= 0.5 * frames
        out: np.ndarray = sorted_values[_nearest(np.broadcast_to(mid, (k, n)), q, n, cols), cols]
        return out
    # each column's stable order: (value, row) keys are unique, so the sort needs no stability, and
    # numpy sorts complex numbers by their real part, then the imaginary (NaN real parts last, by row,
    # as a stable argsort puts them): 0.48 M machine instructions per call on a (250, 9) window, 0.80 M
    # with argsort(kind="stable") (docs/fidelity.md, "Session 17, review 4")
    key = np.empty((k, n), dtype=complex)
    key.real = values.T
    key.imag = np.arange(n)
    key.sort(axis=1)
    order = key.imag.astype(np.intp)                  # (k, n)
    w = frames[order]
    mid = np.cumsum(w, axis=1)
    mid -= 0.5 * w
    out = values[order[cols, _nearest(mid, q, n, cols)], cols]
    return out


def _nearest(mid: np.ndarray, q: np.ndarray, n: int, cols: np.ndarray) -> np.ndarray:
    """Per row j of ``mid`` (k, n: the sorted samples' middle frames), the position of the middle
    nearest to the ``q[j]`` point between the first and the last (a tie: the later) (k,)."""
    first, last = mid[:, 0], mid[:, -1]
    target = np.asarray(q, dtype=float) * (last - first) + first
    pos = (mid < target[:, None]).sum(axis=1)          # np.searchsorted(mid[j], target[j]) per row
    above, below = mid[cols, np.minimum(pos, n - 1)], mid[cols, np.maximum(pos - 1, 0)]
    pos -= (pos == n) | ((pos > 0) & (target - below < above - target))      # the nearer middle, ties up
    return pos


def nearest_rank(values: np.ndarray, q: float) -> np.ndarray:
    """The nearest-rank ``q`` quantile of ``values`` along its first axis (every sample one
    frame): ``sorted(values)[int(q (n - 1) + 0.5)]`` per column."""
    k = min(int(q * (len(values) - 1) + 0.5), len(values) - 1)
    out: np.ndarray = np.partition(values, k, axis=0)[k]
    return out
