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


def frame_weighted(values: np.ndarray, frames: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Per column j of ``values`` (n, k), its ``q[j]`` quantile when sample i stands for
    ``frames[i]`` (> 0) frames: the sample whose middle frame, in sorted order, is nearest to
    the ``q[j]`` point between the first sample's middle and the last's (k,).  With equal
    ``frames`` this is the nearest-rank quantile the window uses elsewhere,
    ``sorted(values[:, j])[int(q[j] (n - 1) + 0.5)]``."""
    order = np.argsort(values, axis=0, kind="stable")
    w = frames[order]
    mid = np.cumsum(w, axis=0) - 0.5 * w
    target = np.asarray(q, dtype=float) * (mid[-1] - mid[0]) + mid[0]
    out = np.empty(values.shape[1])
    n = len(values)
    for j in range(values.shape[1]):
        m, t = mid[:, j], target.item(j)
        k = int(np.searchsorted(m, t))
        if k == n or (k > 0 and t - m.item(k - 1) < m.item(k) - t):
            k -= 1
        out[j] = values.item(order.item(k, j), j)
    return out


def nearest_rank(values: np.ndarray, q: float) -> np.ndarray:
    """The nearest-rank ``q`` quantile of ``values`` along its first axis (every sample one
    frame): ``sorted(values)[int(q (n - 1) + 0.5)]`` per column."""
    k = min(int(q * (len(values) - 1) + 0.5), len(values) - 1)
    out: np.ndarray = np.partition(values, k, axis=0)[k]
    return out
