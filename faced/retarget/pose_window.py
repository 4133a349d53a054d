"""The head poses a rest window holds: pose features for the leakage regression and the
familiarity counts.

* :func:`pose_features` / :func:`pose_features_many`: (yaw, pitch, roll, yaw^2, pitch^2) in
  units of 30 degrees, the regressors of :class:`faced.retarget.baseline.AdaptiveRest`'s
  per-measure pose leakage;
* :class:`PoseCounts`: the window's (yaw, pitch) and roll as counts per whole degree, so
  the rest can tell how well it knows a head pose (:data:`FAMILIAR` samples near it).

Pure module: numpy only.
"""

from __future__ import annotations

import numpy as np

__all__ = ["FAMILIAR", "FEATURES", "PoseCounts", "pose_features", "pose_features_many"]

FEATURES = ("yaw", "pitch", "roll", "yaw^2", "pitch^2")
_ANGLE_UNIT = 30.0
#: a head pose is familiar once the window holds FAMILIAR samples within _NEAR_BINS whole
#: degrees of its yaw and pitch (roll is in the image plane: the similarity alignment removes it)
_NEAR_BINS = 3
FAMILIAR = 10.0
_HIST_DEG = 90
#: the lids also wait for a familiar roll (within this many degrees): dlib's lid points at an
#: in-plane tilt not seen yet on this person read a blink on both eyes (carphone, his roll
#: past 24 degrees for the first time: 0.46, MediaPipe <= 0.02)
_ROLL_BINS = 6


def _bin(angle: float) -> int:
    """The histogram row/column of an angle in degrees (whole degrees, clipped to +-90)."""
    a = float(angle)
    return int(min(max(round(a), -_HIST_DEG), _HIST_DEG)) + _HIST_DEG if a == a else _HIST_DEG


def pose_features(angles: tuple[float, float, float]) -> np.ndarray:
    """(yaw, pitch, roll, yaw^2, pitch^2) in units of 30 degrees."""
    y, p, r = (a / _ANGLE_UNIT for a in angles)
    return np.array([y, p, r, y * y, p * p])


def pose_features_many(angles: np.ndarray) -> np.ndarray:
    """:func:`pose_features` of each row of ``angles`` ((n, 3) degrees); (n, 5)."""
    a = np.asarray(angles, dtype=float) / _ANGLE_UNIT
    return np.column_stack([a, a[:, 0] ** 2, a[:, 1] ** 2])


class PoseCounts:
    """A window's head poses as counts per whole degree: (yaw, pitch) jointly, roll alone."""

    def __init__(self) -> None:
        self._hist = np.zeros((2 * _HIST_DEG + 1, 2 * _HIST_DEG + 1), dtype=np.int32)
        self._roll_hist = np.zeros(2 * _HIST_DEG + 1, dtype=np.int32)

    def clear(self) -> None:
        self._hist[:] = 0
        self._roll_hist[:] = 0

    def add(self, angles: tuple[float, float, float] | np.ndarray, count: int = 1) -> None:
        """Count one sample's (yaw, pitch, roll) in degrees (``count`` -1 takes it out)."""
        self._hist[_bin(angles[0]), _bin(angles[1])] += count
        self._roll_hist[_bin(angles[2])] += count

    def near(self, angles: tuple[float, float, float]) -> int:
        """The samples within ``_NEAR_BINS`` whole degrees of this yaw and pitch."""
        y, p = _bin(angles[0]), _bin(angles[1])
        k = _NEAR_BINS
        return int(self._hist[max(y - k, 0):y + k + 1, max(p - k, 0):p + k + 1].sum())

    def roll_near(self, roll: float) -> int:
        """The samples within ``_ROLL_BINS`` whole degrees of this roll."""
        r, k = _bin(roll), _ROLL_BINS
        return int(self._roll_hist[max(r - k, 0):r + k + 1].sum())
