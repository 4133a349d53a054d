"""Input checks of the retargeting pipeline: is a frame's tracker output usable, and what
does the input look like (the causes ``faced process`` and the daemon's status count).

Consumes :class:`Landmarks` (or None) and optionally the frame image; emits a counter name
and a message for unusable input, and the names of the conditions seen in usable input.
Pure module (numpy; :class:`InputCauses` uses the C kernel of :mod:`._kernel` when built).
"""

from __future__ import annotations

import math

import numpy as np

from faced.retarget import _kernel
from faced.retarget.action_units import MIRROR
from faced.retarget.types import N_LANDMARKS, Landmarks

__all__ = ["validate", "input_causes", "InputCauses", "mirror_landmarks", "INNER", "is_dark"]

#: the points a cut face loses first that every measure needs: nose, eyes and mouth (iBUG
#: 27-67; the jaw contour and the brows may leave the frame of a close face)
INNER = slice(27, N_LANDMARKS)


def validate(lm: Landmarks | None, min_confidence: float) -> tuple[str, str]:
    """("", "") for usable landmarks, else (counter name, message).  A face cut by the
    frame's edge (an eye, nose or mouth point outside the frame: the tracker extrapolated
    it, the measures would read garbage, e.g. the gaze of an eye that is not in the
    picture) is unusable: ``face_cut``, so the weights hold and fade to rest."""
    if lm is None:
        return "no_face", "no face"
    pts = lm.points
    if not isinstance(pts, np.ndarray) or pts.shape != (N_LANDMARKS, 2):
        return "bad_shape", f"landmarks must be a (68, 2) array; got {getattr(pts, 'shape', type(pts).__name__)}"
    if not math.isfinite(pts.sum()):
        return "nonfinite", "non-finite landmarks (NaN or inf)"
    try:
        w, h = lm.frame_size
        ok = w > 0 and h > 0
    except (TypeError, ValueError):
        ok = False
    if not ok:
        return "bad_frame_size", f"frame_size must be (width, height) > 0; got {lm.frame_size!r}"
    if pts.min() < 0.0 or (pts.max() > min(w, h) - 1 and (pts[:, 0].max() > w - 1 or pts[:, 1].max() > h - 1)):
        inner = pts[INNER]
        out = int(((inner < 0.0) | (inner > np.array((w - 1.0, h - 1.0)))).any(axis=1).sum())
        if out:
            return "face_cut", (f"face cut by the frame's edge: {out} of the {len(inner)} eye, nose and mouth "
                                f"points outside the {w}x{h} frame")
    c = lm.confidence
    if not (isinstance(c, (int, float)) and math.isfinite(c)) or c < min_confidence:
        return "low_confidence", f"tracker confidence {c!r} below {min_confidence}"
    return "", ""


def input_causes(lm: Landmarks, frame: np.ndarray | None, previous: np.ndarray | None) -> list[str]:
    """Counters for usable input: ``frozen_frames`` (the same points as the previous frame),
    ``face_at_edge`` (a point within 2 px of the border or outside), ``several_faces`` (the
    tracker saw more than one), ``dark_frames`` (mean intensity below 12 of 255)."""
    out = []
    pts = lm.points
    if previous is not None and previous.shape == pts.shape and (
            pts.tobytes() == previous.tobytes() if previous.dtype == pts.dtype else bool((pts == previous).all())):
        out.append("frozen_frames")         # (equal bytes: equal points; validate() let no NaN through)
    w, h = lm.frame_size
    # x or y below 2, x beyond w - 3 or y beyond h - 3 (whole-array reductions: numpy's
    # per-column ones cost several times more)
    if pts.min() < 2 or (pts.max() > min(w, h) - 3 and (pts - np.array((w - 3.0, h - 3.0))).max() > 0):
        out.append("face_at_edge")          # (no coordinate beyond min(w, h) - 3: none beyond its own)
    return _frame_causes(lm, frame, out)


def _frame_causes(lm: Landmarks, frame: np.ndarray | None, out: list[str]) -> list[str]:
    """``out`` with the causes that are not in the points: several faces, a dark frame."""
    faces = lm.extra.get("faces", 1) if lm.extra else 1
    if isinstance(faces, int) and faces > 1:
        out.append("several_faces")
    if is_dark(frame):
        out.append("dark_frames")
    return out


def is_dark(frame: np.ndarray | None) -> bool:
    """A black (or nearly black) frame: mean intensity below 12 of 255 (every 16th pixel).
    Counted as ``dark_frames`` with or without a face found in it (a covered lens, a camera
    that delivers black frames: the cause of the ``no_face`` the user sees)."""
    return frame is not None and bool(frame.size) and float(frame[::16, ::16].mean()) < 12.0


class InputCauses:
    """:func:`input_causes` for one stream of frames, keeping the previous frame's points
    (``reset()`` when the face is lost).  The point checks of float64 (68, 2) landmarks
    run in the C kernel (:mod:`._kernel`) when it is built (``kernel=False``: numpy)."""

    def __init__(self, kernel: bool = True) -> None:
        self._prev: np.ndarray | None = None
        self._kern = _kernel.kernels() if kernel else None
        self._has = False            # the kernel's other buffer holds the previous frame
        if self._kern is not None:
            self._buf = (np.zeros((N_LANDMARKS, 2)), np.zeros((N_LANDMARKS, 2)))
            self._wh = np.zeros(2)
            self._size: tuple[float, float] | None = None    # the frame size in _wh
            # one block per buffer holding this frame; its item 1 the other buffer (or 0: none)
            self._blocks = (_kernel.Block(self._buf[0], self._buf[1], N_LANDMARKS, self._wh),
                            _kernel.Block(self._buf[1], self._buf[0], N_LANDMARKS, self._wh))
            self._other = (int(self._blocks[0].ints[1]), int(self._blocks[1].ints[1]))
            self._cur = 0

    @property
    def kernel(self) -> bool:
        return self._kern is not None

    def reset(self) -> None:
        self._prev = None
        self._has = False

    def __call__(self, lm: Landmarks, frame: np.ndarray | None) -> list[str]:
        pts = lm.points
        if self._kern is None or pts.dtype != np.float64 or pts.shape != (N_LANDMARKS, 2):
            self._has = False
            out = input_causes(lm, frame, self._prev)
            self._prev = pts
            return out
        cur = self._cur
        np.copyto(self._buf[cur], pts)
        size = lm.frame_size
        if size != self._size:
            self._wh[:] = size
            self._size = size
        block = self._blocks[cur]
        block.ints[1] = self._other[cur] if self._has else 0
        flags = self._kern.inspect(block.ptr)
        self._cur, self._has, self._prev = 1 - cur, True, pts
        out = []
        if flags & 2:
            out.append("frozen_frames")
        if flags & 4:
            out.append("face_at_edge")
        return _frame_causes(lm, frame, out)


def mirror_landmarks(points: np.ndarray, width: int) -> np.ndarray:
    """Landmarks of a mirrored (selfie-view) frame as an unmirrored camera would see them."""
    out = points[MIRROR].copy()
    out[:, 0] = (width - 1) - out[:, 0]
    return out
