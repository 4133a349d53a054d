"""How doubtful the dlib tracker's fit on a frame is, from the fit itself (the tracker runs
a detection when the score reaches 1; faced.devices.trackers.dlib, "Verify only when the
fit is doubtful").

Consumes the frame-to-frame non-rigid change of the points, the box the fit ran in and the
box its points imply, the box thumbnails (this frame's, the previous frame's, the last
confirmed one's) and the tracker's options; emits the score.  Pure module (numpy).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from faced.devices.trackers.dlib import DlibOptions

__all__ = ["Box", "fit_doubt"]

Box = tuple[float, float, float, float]


def fit_doubt(jump: float, box: Box, fitted: Box,
              look: np.ndarray | None, last_look: np.ndarray | None, confirmed_look: np.ndarray | None,
              options: DlibOptions) -> float:
    """How doubtful a fit is, from the fit itself: the largest of ``jump``, the non-rigid
    change of the points since the previous frame (:func:`nonrigid_change`), over
    ``jump_scale``, the shift of the box the
    fitted points imply (``fitted``) from the ``box`` they were fitted in (box sizes) over
    ``shift_scale``, and how far the box thumbnail ``look`` fell below ``cut_correlation``
    against the previous frame's and below ``drift_correlation`` against the last
    confirmed one (1 at the threshold).  >= 1: check the face with the detector."""
    score = jump / options.jump_scale
    size = max(box[2] - box[0], box[3] - box[1], 1.0)
    shift = float(np.hypot(fitted[0] + fitted[2] - box[0] - box[2], fitted[1] + fitted[3] - box[1] - box[3]))
    shift /= 2 * size
    score = max(score, shift / options.shift_scale)
    if look is None:
        return float("inf")
    for ref, threshold in ((last_look, options.cut_correlation), (confirmed_look, options.drift_correlation)):
        if ref is not None:
            corr = float(np.dot(look, ref))
            score = max(score, (1.0 - corr) / max(1.0 - threshold, 1e-6))
    return score
