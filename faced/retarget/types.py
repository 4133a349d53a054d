"""The data that flows through face retargeting: tracker output in, weights out.

Consumed: :class:`Landmarks`, one per tracked video frame (or None when the tracker
found no face; defined in :mod:`faced.core.landmarks` and re-exported here), produced by
the trackers in ``faced.devices.trackers`` or read from a landmark file.  Emitted:
:class:`RetargetResult`, the action units, ARKit weights, head pose and gaze for that
frame, produced by :class:`faced.retarget.pipeline.Retargeter`.

Conventions:

* ``points`` are the 68 iBUG 300-W landmarks, 0-based (jaw 0-16, right brow 17-21,
  left brow 22-26, nose 27-35, right eye 36-41, left eye 42-47, outer lips 48-59,
  inner lips 60-67), in image pixels, x to the right, y down.  "Left"/"right" are always
  the subject's own sides (so the subject's left eye, 42-47, is on the image's right for
  an unmirrored camera).
* Angles are degrees in faced's frame (see :mod:`faced.channels`): yaw > 0 turns the face
  to the subject's left, pitch > 0 looks up, roll > 0 tilts the top of the head toward
  the subject's right shoulder.

Pure module: standard library and numpy only.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from faced.core.landmarks import N_LANDMARKS, Landmarks

__all__ = ["N_LANDMARKS", "PAPER_AU_KEYS", "Landmarks", "RetargetResult"]


#: Sided action-unit keys use the subject's side: ``AU12L`` is the subject's left corner.
PAPER_AU_KEYS: tuple[str, ...] = (
    "AU27", "AU2L", "AU2R", "AU4L", "AU4R", "AU5L", "AU5R", "AU43L", "AU43R",
    "AU12L", "AU12R", "AU14L", "AU14R",
)


@dataclass(slots=True)
class RetargetResult:
    """What :meth:`Retargeter.update` emits for one frame.

    ``weights``: ``{ARKit name: value in [0, 1]}`` after mapping and smoothing (scaled
    down by the face presence fade).  ``aus``: ``{AU key: weight in [0, 1]}``
    (:data:`PAPER_AU_KEYS` plus the extra AUs, see :mod:`faced.retarget.action_units`),
    smoothed.  ``head``: (yaw, pitch, roll) degrees after offsets and limits; ``quat``:
    (x, y, z, w) of that rotation in the glTF frame.  ``gaze``: ``{"left": (yaw, pitch),
    "right": (yaw, pitch)}`` degrees, or None when unknown.  ``face``: a face was
    measured this frame.  ``confidence``: the source strength in [0, 1] (tracker
    confidence, faded in and out when the face comes and goes).  ``calibrated``: a
    neutral face is set.  ``t``: the frame time.  ``note``: why a frame was not
    measured ("no face", "non-finite landmarks", "calibrating 5/20"...), or "".
    ``arkit``: the same weights as an (N_ARKIT,) array in the order of
    ``faced.channels.ARKIT_NAMES``, NaN for channels not driven (for consumers that
    work on arrays: no per-frame dictionary walk), or None.  ``implausible``: the face
    regions (``faced.retarget.regions.REGIONS``: "brows", "eyeL", "eyeR", "mouth") whose
    shape was implausible this frame (a hand over the mouth, crossed lids or lips), held
    at their last good values and fading to rest; () when every region was measured.
    """

    weights: dict[str, float]
    aus: dict[str, float]
    head: tuple[float, float, float]
    quat: tuple[float, float, float, float]
    gaze: dict[str, tuple[float, float]] | None
    face: bool
    confidence: float
    calibrated: bool
    t: float = 0.0
    note: str = ""
    arkit: Any = None
    implausible: tuple[str, ...] = ()
