"""The tracker interface: a BGR frame in, 68 iBUG landmarks (or None) out.

A tracker consumes one frame at a time (``track(frame_bgr, t)``, frames in capture
order) and emits :class:`faced.core.landmarks.Landmarks`: the 68 points in image pixels,
a confidence in [0, 1], and what else it knows (irises, learned blendshape scores, head
pose, a dense mesh in ``extra``).  It returns None when it sees no face.  Trackers may
keep state between frames (a box from the previous landmarks); ``reset()`` forgets it.

Trackers are chosen by name (:func:`create`): ``dlib`` (default), ``mediapipe``
(optional extra), ``replay`` (landmark files).  A new tracker is a module with a
``Tracker`` subclass and an ``Options`` dataclass, registered in :data:`TRACKERS`
(see docs/capture.md, "Plugging in another tracker").
"""

from __future__ import annotations

import importlib
import time
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from faced.errors import ConfigError, DeviceError
from faced.core.landmarks import Landmarks

#: name -> "module:Class" of each tracker (imported only when chosen).
TRACKERS: dict[str, str] = {
    "dlib": "faced.devices.trackers.dlib:DlibTracker",
    "mediapipe": "faced.devices.trackers.mediapipe:MediaPipeTracker",
    "replay": "faced.devices.trackers.replay:ReplayTracker",
}


class TrackerError(DeviceError):
    """A tracker cannot start (missing library or model) or cannot process a frame."""


@dataclass
class TrackerStats:
    """What a tracker counts: frames, faces found, detections run, several-faces events,
    bad frames, the fit-quality checks run on a mirrored crop (dlib) and how many of them
    stopped early, and the time spent per call (milliseconds, last 256 calls)."""

    frames: int = 0
    faces: int = 0
    detections: int = 0
    several_faces: int = 0
    bad_frames: int = 0
    mirror_fits: int = 0
    mirror_stops: int = 0
    times_ms: list[float] = field(default_factory=list)

    def add_time(self, ms: float) -> None:
        self.times_ms.append(ms)
        if len(self.times_ms) > 256:
            del self.times_ms[:128]

    def summary(self) -> dict[str, Any]:
        med, p99 = median_p99(self.times_ms) if self.times_ms else (0.0, 0.0)
        return {
            "frames": self.frames, "faces": self.faces, "detections": self.detections,
            "several_faces": self.several_faces, "bad_frames": self.bad_frames,
            "mirror_fits": self.mirror_fits, "mirror_stops": self.mirror_stops,
            "face_ratio": (self.faces / self.frames) if self.frames else 0.0,
            "ms_median": med, "ms_p99": p99,
        }


def median_p99(xs: list[float]) -> tuple[float, float]:
    """``np.median(xs)`` and ``np.percentile(xs, 99)`` (linear), the same floats, from one
    sort: ~10 us instead of ~0.3 ms on a 300-value window (health runs on the tracking
    thread's GIL every 0.25 s)."""
    a = sorted(xs)
    n = len(a)
    med = (a[(n - 1) // 2] + a[n // 2]) / 2.0
    pos = (n - 1) * 0.99
    lo = int(pos)
    hi = min(lo + 1, n - 1)
    g, d = pos - lo, a[hi] - a[lo]
    return float(med), float(a[lo] + d * g if g < 0.5 else a[hi] - d * (1.0 - g))


class Tracker:
    """Base class: the public ``track`` checks the frame and times the call; a tracker
    overrides ``_track`` (and ``_close``/``_reset`` when it holds resources or state)."""

    name: ClassVar[str] = "?"
    Options: ClassVar[type] = object
    #: whether ``track`` also takes grey (H, W) uint8 frames (what it works on anyway)
    accepts_grey: ClassVar[bool] = False

    def __init__(self, options: Any = None) -> None:
        self.options = options if options is not None else self.Options()
        self.stats = TrackerStats()
        self._closed = False

    def track(self, frame_bgr: np.ndarray | None, t: float) -> Landmarks | None:
        """Landmarks of the (largest) face in ``frame_bgr`` captured at ``t``, or None."""
        if self._closed:
            raise TrackerError(f"tracker {self.name} is closed")
        if frame_bgr is not None:
            check_frame(frame_bgr, self.accepts_grey)
        t0 = time.perf_counter()
        try:
            lm = self._track(frame_bgr, t)
        finally:
            self.stats.add_time((time.perf_counter() - t0) * 1000.0)
        self.stats.frames += 1
        if lm is not None:
            self.stats.faces += 1
        return lm

    @classmethod
    def prepare_background_load(cls, options: Any = None) -> bool:
        """Import what building a tracker needs (on the calling thread) and say whether
        the rest of the build can run on a thread beside the daemon's ticks without
        holding the GIL for long.  False here: build it before the ticks."""
        return False

    def reset(self) -> None:
        """Forget any face followed so far (the next frame runs a full detection)."""
        self._reset()

    def close(self) -> None:
        """Release models and native resources.  Idempotent."""
        if not self._closed:
            self._closed = True
            self._close()

    def __enter__(self) -> Tracker:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # hooks
    def _track(self, frame_bgr: np.ndarray | None, t: float) -> Landmarks | None:
        raise NotImplementedError

    def _reset(self) -> None:
        pass

    def _close(self) -> None:
        pass


def check_frame(frame: np.ndarray, grey: bool = False) -> None:
    """Raise :class:`TrackerError` unless ``frame`` is a BGR uint8 image (H, W, 3), or with
    ``grey`` also a grey one (H, W)."""
    if not isinstance(frame, np.ndarray):
        raise TrackerError(f"a frame must be a numpy array, got {type(frame).__name__}")
    if frame.dtype != np.uint8 or not ((frame.ndim == 3 and frame.shape[2] == 3) or (grey and frame.ndim == 2)):
        raise TrackerError(f"a frame must be a BGR uint8 image of shape (H, W, 3){' or grey (H, W)' * grey}, "
                           f"got {frame.dtype} {frame.shape}")
    if frame.shape[0] < 16 or frame.shape[1] < 16:
        raise TrackerError(f"frame too small: {frame.shape[1]}x{frame.shape[0]} (at least 16x16)")


def eye_distance(points: np.ndarray) -> float:
    """Distance between the outer eye corners (iBUG 36 and 45)."""
    return float(np.hypot(*(points[45] - points[36])))


def nonrigid_change(a: np.ndarray, b: np.ndarray) -> float:
    """Mean distance between ``b`` and ``a`` after the best similarity alignment of ``a``
    onto ``b``, in units of ``b``'s eye distance."""
    za = a[:, 0] + 1j * a[:, 1]
    zb = b[:, 0] + 1j * b[:, 1]
    ca, cb = za - za.mean(), zb - zb.mean()
    denom = np.vdot(ca, ca).real
    if denom <= 0:
        return float("inf")
    s = np.vdot(ca, cb) / denom
    resid = np.abs(s * ca - cb).mean()
    iod = eye_distance(b)
    return float(resid / iod) if iod > 0 else float("inf")


def tracker_class(name: str, path: str = "tracker") -> type[Tracker]:
    """The Tracker class registered as ``name``; ConfigError naming the allowed ones."""
    if name not in TRACKERS:
        raise ConfigError(path, name, "one of " + ", ".join(TRACKERS))
    module_name, cls_name = TRACKERS[name].split(":")
    module = importlib.import_module(module_name)
    return getattr(module, cls_name)


def create(name: str, options: Any = None, path: str = "tracker") -> Tracker:
    """Build the tracker ``name`` with its options (a dataclass of its ``Options`` type,
    or a plain dict validated into one)."""
    cls = tracker_class(name, path)
    if isinstance(options, dict):
        from faced.schema import build
        options = build(cls.Options, options, path=f"{path}_options")
    return cls(options)


__all__ = ["TRACKERS", "median_p99",
           "TrackerError",
           "TrackerStats",
           "Tracker",
           "check_frame",
           "eye_distance",
           "nonrigid_change",
           "tracker_class",
           "create"]
