"""A tracker's learned blendshapes (MediaPipe's) through faced's filters: the ``learned``
and ``hybrid`` retarget methods.

Consumes per frame the tracker's ``Landmarks.blendshapes`` (``{ARKit name: score}``) or
None; emits the smoothed scores of the channels this method takes from the tracker, as
an array in the order of :attr:`LearnedChannels.names`.  ``learned`` takes every ARKit
channel the tracker gives (eyeLook* included); ``hybrid`` takes only the configured
``learned_channels`` and leaves the rest to the action units.  The One Euro parameters
are the regions' (brows, eyes, mouth), so both methods feel the same downstream.  Pure
module.
"""

from __future__ import annotations

import numpy as np

from faced import channels
from faced.errors import ConfigError
from faced.retarget.filters import OneEuro
from faced.retarget.options import FilterOptions, RegionFilter

__all__ = ["LearnedChannels"]


class LearnedChannels:
    """Smoothed learned blendshape scores (module doc)."""

    def __init__(self, method: str, hybrid_channels: tuple[str, ...], filters: FilterOptions) -> None:
        if method == "learned":
            names = tuple(n for n in channels.ARKIT_NAMES if n != "tongueOut")
        else:
            bad = [n for n in hybrid_channels if channels.canonical(n) not in channels.ARKIT_NAMES]
            if bad:
                raise ConfigError("learned_channels", bad, "ARKit blendshape names")
            want = {channels.canonical(n) for n in hybrid_channels}
            names = tuple(n for n in channels.ARKIT_NAMES if n in want)
        self.names = names
        self.method = method
        mc, beta, dc = np.empty(len(names)), np.empty(len(names)), np.empty(len(names))
        for i, n in enumerate(names):
            r: RegionFilter = (filters.brows if n.startswith("brow") else filters.eyes if n.startswith("eye")
                               else filters.mouth)
            mc[i], beta[i], dc[i] = r.min_cutoff, r.beta, r.d_cutoff
        self._filter = OneEuro(len(names), mc, beta, dc)
        self._smooth = filters.enabled
        self.last: np.ndarray | None = None

    def reset(self) -> None:
        self._filter.reset()
        self.last = None

    def update(self, scores: dict[str, float] | None, t: float) -> bool:
        """Feed one frame's scores; False when the frame has none (the last stay)."""
        if not scores:
            return False
        x = np.array([scores.get(n, 0.0) for n in self.names], dtype=float)
        np.clip(x, 0.0, 1.0, out=x)
        self.last = self._filter(x, t) if self._smooth else x
        return True
