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

__all__ = ["FrameResult", "record", "retarget"]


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


def record(fr: FrameResult, digits: int = 5) -> dict[str, Any]:
    """The offline JSON object of one frame (values rounded to ``digits``)."""
    r = fr.result
    yaw, pitch, roll = r.head
    return {
        "i": fr.i,
        "t": round(fr.t, 6),
        "face": bool(r.face),
        "aus": {k: round(v, digits) for k, v in r.aus.items()},
        "weights": {k: round(v, digits) for k, v in r.weights.items()},
        "head": {"yaw": round(yaw, 3), "pitch": round(pitch, 3), "roll": round(roll, 3)},
    }
