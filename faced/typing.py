"""The protocols faced's parts are written against, in one place.

:class:`Tracker`: consumes BGR frames in capture order and emits
:class:`faced.core.landmarks.Landmarks` (or None when it sees no face).  Every tracker in
``faced.devices.trackers`` (dlib, mediapipe, replay) satisfies it through
:class:`faced.devices.trackers.base.Tracker`; any other object with these methods can be
handed to the webcam source or ``faced process`` as well.

(The Source and Sink protocols join this module with the engine split.)
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

if TYPE_CHECKING:
    import numpy as np

    from faced.core.landmarks import Landmarks

__all__ = ["Tracker"]


@runtime_checkable
class Tracker(Protocol):
    """A face tracker: ``track`` one frame (``None`` only for trackers that replay
    landmarks), ``reset`` to forget the followed face, ``close`` to free the model;
    ``stats.summary()`` says what it counted (frames, faces, detections, times)."""

    name: str
    stats: Any

    def track(self, frame_bgr: np.ndarray | None, t: float) -> Landmarks | None: ...

    def reset(self) -> None: ...

    def close(self) -> None: ...
