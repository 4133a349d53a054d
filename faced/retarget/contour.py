"""The smile's share of the jaw contour, learned per person, taken off the published pitch.

A smile lifts dlib's jaw contour (points 0-2 / 14-16: the cheeks bulge under the silhouette
it follows) by 2-7 % of the eye-corner distance on some faces and under 1 % on others
(docs/fidelity.md, round 16); the pose solve, whose only rigid points far below the eyes
these are, reads that lift as a pitch: wolfgang's head nods 2-3.5 degrees per full laugh.

:class:`ContourSmile` learns, per person and from the frames seen so far only, how the
contour's mean height in the eyes' frame (origin the eye corners' centre, y across the eye
line, unit the eye-corner distance) moves with the mouth's width (a smile's widening, in the
same unit): a ridge regression whose ridge keeps the share near 0 until the mouth's width
has varied.  Both are read on the image points, before any pose, so there is no loop
through the frontalisation.  The frame's learned lift times the solve's pitch per contour
lift (:func:`pitch_per_lift`, once per model) is taken off the published pitch only, after
the measures: the frontalisation and every weight stay as they were (taking the lift off
the points before the solve reads the same pitch but moves the smile measures, round 17).
"""

from __future__ import annotations

import functools
import math

import numpy as np

from faced.errors import ConfigError

__all__ = ["CONTOUR", "LEARN_EVERY", "MEMORY", "RIDGE", "ContourSmile", "generic_pitch_per_lift", "pitch_per_lift"]

#: dlib's jaw contour points in the pose solve's rigid set (action_units.RIGID)
CONTOUR = (0, 1, 2, 14, 15, 16)
#: the ridge, in squared eye distances (a mouth's width varies with an sd of 0.03-0.1 eye
#: distances over a laugh): a still or talking mouth learns a share near 0
RIDGE = 0.01
#: learn from one frame in this many (the statistics move slowly; cost)
LEARN_EVERY = 3
#: the learned frames' memory: each weighs (1 - 1 / MEMORY) of the one after it, so the share
#: follows the person in front of the camera (about 90 s of frames at 30 fps; a new person's
#: own share has taken over after a few of these)
MEMORY = 900
#: x, y of the eye corners, the mouth corners and the contour in a flat (68, 2) array
_FLAT = np.array([2 * i + j for i in (36, 39, 42, 45, 48, 54, *CONTOUR) for j in (0, 1)])


def pitch_per_lift(model: np.ndarray) -> float:
    """Degrees of the pose solve's pitch per unit of the contour's mean lift down the eyes'
    frame (eye distances), for ``model`` (68, 3) seen frontal at 60 cm: the solve run on
    its projection with the contour points moved 0.01 eye distance down, and without."""
    from faced.retarget.pose import R0, PoseSolver, camera_matrix, project
    size = (640, 480)
    k = camera_matrix(size)
    img = project(model, R0, np.array([0.0, 0.0, 600.0]), k)
    d = float(np.hypot(*((img[42] + img[45] - img[36] - img[39]) / 2)))
    moved = img.copy()
    moved[list(CONTOUR), 1] += 0.01 * d
    a, b = PoseSolver().solve(img, size), PoseSolver().solve(moved, size)
    if a is None or b is None:
        return 0.0
    return (b.angles[1] - a.angles[1]) / 0.01


@functools.cache
def generic_pitch_per_lift() -> float:
    """:func:`pitch_per_lift` of the generic FACE_MODEL (+49.7 degrees per eye distance:
    a lift of 1 % of the eye distance reads 0.5 degrees of pitch), computed once."""
    from faced.retarget.pose import FACE_MODEL
    return pitch_per_lift(FACE_MODEL)


class ContourSmile:
    """Online ridge regression of the contour's mean eye-frame height on the mouth width,
    over an exponentially fading memory of ``memory`` learned frames; ``__call__`` returns the
    frame's learned smile lift (then learns from the frame)."""

    def __init__(self, ridge: float = RIDGE, memory: int = MEMORY) -> None:
        if not ridge > 0:
            raise ConfigError("ContourSmile.ridge", ridge, "a number > 0 (squared eye distances)")
        if not memory >= 1:
            raise ConfigError("ContourSmile.memory", memory, "a number of learned frames >= 1")
        self.ridge = float(ridge)
        self._keep = 1.0 - 1.0 / float(memory)
        self.reset()

    def reset(self) -> None:
        """Forget the person (no frames seen)."""
        self.n = 0
        self._seen = 0
        self._w = self._sm = self._smm = self._sy = self._sym = 0.0
        self._mm = 0.0
        self.gain = 0.0

    def __call__(self, pts: np.ndarray, learn: bool = True) -> float:
        """``pts`` (68, 2) image points -> the contour's learned smile lift on this frame
        (eye distances down the eyes' frame: negative when a smile lifts it; 0 until
        learned or when the eye corners coincide).  ``learn`` False: the frame is only read
        (a repeated frame teaches nothing)."""
        if learn:
            self._seen += 1
        learn = learn and (self._seen % LEARN_EVERY == 1 or LEARN_EVERY == 1)
        v = pts.ravel()[_FLAT if learn else _FLAT[:12]].tolist()     # (68, 2) row-major
        ax, ay, bx, by, cx, cy, dx, dy, lx, ly, rx, ry = v[:12]
        ex = (cx + dx - ax - bx) / 2
        ey = (cy + dy - ay - by) / 2
        d2 = ex * ex + ey * ey
        if not d2 > 0:
            return 0.0
        d = math.sqrt(d2)
        m = math.hypot(rx - lx, ry - ly) / d
        lift = self.gain * (m - self._mm)
        if learn:
            ox = sum(v[12::2]) / 6 - (ax + bx + cx + dx) / 4
            oy = sum(v[13::2]) / 6 - (ay + by + cy + dy) / 4
            self._learn((ex * oy - ey * ox) / d2, m)      # across the eye line, / d
        return lift

    def _learn(self, y: float, m: float) -> None:
        self.n += 1
        k = self._keep                      # the older frames fade (MEMORY)
        self._w = self._w * k + 1.0
        self._sm = self._sm * k + m
        self._smm = self._smm * k + m * m
        self._sy = self._sy * k + y
        self._sym = self._sym * k + y * m
        w = self._w
        mm = self._sm / w
        var = max(self._smm / w - mm * mm, 0.0)
        self._mm = mm
        self.gain = (self._sym / w - mm * self._sy / w) / (var + self.ridge)
