"""Offline retargeting: landmarks per input frame in, one record per input frame out
(what ``faced process`` and ``faced fit`` run).

Consumes ``(i, t, landmarks or None, frame image or None)`` tuples in frame order (from
:class:`faced.offline.video.LandmarkSource`, which reads videos, image folders and
landmark files); emits :class:`FrameResult` per input frame in order.  This module
imports no device code.

:func:`record` turns a result into the JSON object of the offline format::

    {"i": 0, "t": 0.0, "face": true, "aus": {"AU27": ..}, "weights": {"jawOpen": ..},
     "head": {"yaw": .., "pitch": .., "roll": ..}}
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from faced.retarget.pipeline import Retargeter
from faced.retarget.types import Landmarks, RetargetResult

__all__ = ["FrameResult", "record", "retarget", "rounded"]


@dataclass(frozen=True)
class FrameResult:
    """One input frame: index, media time, the tracker's landmarks and the pipeline's result."""

    i: int
    t: float
    landmarks: Landmarks | None
    result: RetargetResult


def retarget(source: Iterable[tuple[int, float, Landmarks | None, np.ndarray | None]], retargeter: Retargeter,
             use_frames: bool = True) -> Iterator[FrameResult]:
    """Run the pipeline over every frame of ``source`` (frames feed the pupil finder)."""
    for i, t, lm, image in source:
        res = retargeter.update(lm, t, frame=image if use_frames else None)
        yield FrameResult(i, t, lm, res)


def rounded(*dicts: dict[str, float], digits: int = 5) -> list[dict[str, float]]:
    """``[{k: round(v, digits)} for each dict]`` with the same floats, in array arithmetic.

    ``round(x, n)`` is the double nearest to ``N / 10**n``, N the integer nearest to the
    exact ``x * 10**n`` (half to even).  ``rint(x * 10**n)`` is that N unless the product's
    rounding error moves it across a half; values within 1e-6 of a half go through
    ``round()``, and so does everything when a value is huge, not finite or not a float.
    Dividing the integer N by the exact ``10**n`` (n <= 22) is the correctly rounded
    quotient, which is ``round``'s result.
    """
    vals = [v for d in dicts for v in d.values()]
    scale = 10.0 ** digits
    a = np.array(vals) if 0 <= digits <= 22 else None
    if a is None or a.dtype != np.float64 or not (np.abs(a) < 2.0 ** 50 / scale).all() \
            or not all(type(v) is float for v in vals):
        return [{k: round(v, digits) for k, v in d.items()} for d in dicts]
    s = a * scale
    r = np.rint(s)
    out = (r / scale).tolist()
    odd = np.abs(np.abs(s - r) - 0.5) < 1e-6
    if odd.any():
        for j in np.flatnonzero(odd).tolist():
            out[j] = round(vals[j], digits)
    res, j = [], 0
    for d in dicts:
        res.append(dict(zip(d, out[j:j + len(d)])))
        j += len(d)
    return res


def record(fr: FrameResult, digits: int = 5) -> dict[str, Any]:
    """The offline JSON object of one frame (values rounded to ``digits``, as ``round()``)."""
    r = fr.result
    yaw, pitch, roll = r.head
    aus, weights = rounded(r.aus, r.weights, digits=digits)
    return {
        "i": fr.i,
        "t": round(fr.t, 6),
        "face": bool(r.face),
        "aus": aus,
        "weights": weights,
        "head": {"yaw": round(yaw, 3), "pitch": round(pitch, 3), "roll": round(roll, 3)},
    }
