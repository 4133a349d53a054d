"""The retargeting pipeline: one :class:`Landmarks` per frame in, one
:class:`RetargetResult` out.

Stages (all prepared at construction): validate -> head pose (solvePnP) -> rotation
compensation and similarity alignment to the neutral -> AU states and weights (the
paper's Tables I and II plus extra AUs) -> neutral capture -> One Euro smoothing ->
AU-to-ARKit mapping -> gaze -> presence fade.

Usage::

    rt = Retargeter(RetargetOptions())
    res = rt.update(landmarks_or_None, t, frame=bgr_image_or_None)
    rt.calibrate()                     # re-capture the neutral from the next 20 face frames
    rt.save_neutral(path); rt.load_neutral(path)

Not thread-safe: one thread (the capture thread of the webcam source, or the offline
command) owns a Retargeter.  ``calibrate()`` only sets a flag and may be called from
another thread.
"""

from __future__ import annotations

from faced.retarget.options import RetargetOptions
from faced.retarget.types import Landmarks, RetargetResult


class Retargeter:
    """Landmarks -> action units -> weights, pose and gaze."""

    def __init__(self, options: RetargetOptions | None = None) -> None:
        self.options = options or RetargetOptions()
        raise NotImplementedError("being written (interface committed first)")

    def update(self, lm: Landmarks | None, t: float, frame=None) -> RetargetResult:  # noqa: ANN001
        """Process one frame.  ``lm`` None means no face; ``frame`` (BGR uint8 image) is
        used only for pupil localisation when ``lm.iris`` is None."""
        raise NotImplementedError

    def calibrate(self) -> None:
        """Re-capture the neutral face from the next ``neutral.frames`` face frames."""
        raise NotImplementedError

    def save_neutral(self, path: str | None = None) -> str:
        """Write the neutral face; returns the path written."""
        raise NotImplementedError

    def load_neutral(self, path: str | None = None) -> bool:
        """Load a neutral face; False if the file does not exist."""
        raise NotImplementedError

    @property
    def counters(self) -> dict[str, int]:
        """Counts of frames, faces, bad inputs ("nonfinite", "degenerate"...)."""
        raise NotImplementedError
