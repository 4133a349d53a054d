"""Offline input: a video, an image folder or a landmark file in, landmarks per frame
out (the adapter ``faced process`` and ``faced fit`` drive the pure
:func:`faced.retarget.offline.retarget` with).

Video files and image folders are read through :func:`faced.devices.camera.open_input`
and tracked by a tracker from :mod:`faced.devices.trackers` (dlib by default); landmark
files (OpenFace 2.x ``.csv``, faced ``.jsonl``) are read with
:func:`faced.devices.trackers.replay.read_track`.  Those modules (and OpenCV, dlib,
MediaPipe) are imported only when an input is opened.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from faced.core.landmarks import Landmarks

__all__ = ["LANDMARK_SUFFIXES", "LandmarkSource", "is_landmark_file"]

LANDMARK_SUFFIXES = (".csv", ".jsonl", ".ndjson")


def is_landmark_file(path: str | os.PathLike) -> bool:
    return Path(path).suffix.lower() in LANDMARK_SUFFIXES and Path(path).is_file()


class LandmarkSource:
    """Landmarks per frame from a video/folder (through a tracker) or a landmark file.

    ``len()`` is the number of frames when known (0 otherwise); iterating yields
    ``(i, t, landmarks or None, frame image or None)``.  ``tracker_stats`` is the
    tracker's summary after iterating (None for landmark files).
    """

    def __init__(self, path: str | os.PathLike, tracker: str = "dlib",
                 tracker_options: Any = None) -> None:
        self.path = os.fspath(path)
        self.tracker_name = tracker
        self.tracker_options = tracker_options
        self.tracker_stats: dict[str, Any] | None = None
        self._records = None
        self._input = None
        self.bad_rows = 0
        if is_landmark_file(self.path):
            from faced.devices.trackers.replay import read_track
            track = read_track(self.path)
            self._records = track.records
            self.bad_rows = track.bad_rows
            self.errors = list(track.errors)
        else:
            from faced.devices.camera import open_input
            self._input = open_input(self.path)
            self._input.open()                 # a missing or corrupt file fails here, early
            self.errors = []

    def __len__(self) -> int:
        if self._records is not None:
            return len(self._records)
        if self._input is None:
            return 0
        info: dict[str, Any] = {}
        try:
            info = self._input.info()
        except Exception:  # noqa: BLE001 - only a progress-bar hint
            pass
        for key in ("frames", "frame_count", "count"):
            if isinstance(info.get(key), int) and info[key] > 0:
                return int(info[key])
        files = getattr(self._input, "files", None)
        return len(files) if files else 0

    def __iter__(self) -> Iterator[tuple[int, float, Landmarks | None, np.ndarray | None]]:
        if self._records is not None:
            for rec in self._records:
                yield rec.index, rec.t, rec.landmarks, None
            return
        from faced.devices import trackers
        src = self._input
        if src is None:
            return
        try:
            tracker = trackers.create(self.tracker_name, self.tracker_options)
        except Exception:
            src.close()
            raise
        try:
            i = 0
            while (frame := src.read()) is not None:
                lm = tracker.track(frame.image, frame.pts)
                yield i, float(frame.pts), lm, frame.image
                i += 1
        finally:
            self.tracker_stats = tracker.stats.summary()
            tracker.close()
            src.close()
            if getattr(src, "truncated", False):
                self.errors.append(f"{self.path}: the video ended before the frame count its header "
                                   "announces (truncated)")

    def close(self) -> None:
        if self._input is not None:
            self._input.close()
