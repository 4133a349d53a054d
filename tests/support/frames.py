"""Fused frames for the sink tests."""

from __future__ import annotations

import numpy as np

from faced import channels
from faced.core.frame import FusedFrame

__all__ = ["jaw_frame"]


def jaw_frame(seq: int) -> FusedFrame:
    """Frame ``seq`` with jawOpen 0.25 its only covered channel."""
    v = np.zeros(channels.N_CHANNELS)
    covered = np.zeros(channels.N_CHANNELS, dtype=bool)
    v[channels.INDEX["jawOpen"]] = 0.25
    covered[channels.INDEX["jawOpen"]] = True
    return FusedFrame(seq, 1.7e9 + seq, 100.0 + seq, v, covered, {}, {})
