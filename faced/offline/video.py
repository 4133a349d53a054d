"""Offline input: a video, an image folder or a landmark file in, landmarks per frame
out (the adapter ``faced process`` and ``faced fit`` drive the pure
:func:`faced.retarget.offline.retarget` with).

Video files and image folders are read through :func:`faced.devices.camera.open_input`
and tracked by a tracker from :mod:`faced.devices.trackers` (dlib by default); landmark
files (OpenFace 2.x ``.csv``, faced ``.jsonl``) are read with
:func:`faced.devices.trackers.replay.read_track`.  Those modules (and OpenCV, dlib,
MediaPipe) are imported only when an input is opened.

Grey decoding (``decode="luma"``, the default for trackers that work on grey, dlib): a
tracker that reads grey pixels only gets grey frames.  An MJPG video (what webcams
record) is then decoded by libjpeg to its luma plane alone (``cv2.imdecode`` with
``IMREAD_GRAYSCALE`` of each packet: no chroma, no colour conversion; ~0.5 ms less per
640x480 frame here).  That grey is the JPEG's own Y, which differs from OpenCV's
BGR -> grey of the same frame by ~0.9 levels on average (at most 4), so the landmarks
differ from ``decode="bgr"`` (docs/capture.md has the measured effect).  Other codecs
are decoded to BGR and converted to grey as the tracker itself would (the same
landmarks as ``bgr``).  The frames handed on (to the pupil finder) are then grey too.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from faced.core.landmarks import Landmarks
from faced.devices.frames import ImageFolderInput, VideoFileInput, _cv2

__all__ = ["DECODES", "LANDMARK_SUFFIXES", "LandmarkSource", "LumaVideoInput", "is_landmark_file"]

LANDMARK_SUFFIXES = (".csv", ".jsonl", ".ndjson")
DECODES = ("auto", "luma", "bgr")


class LumaVideoInput(VideoFileInput):
    """A video file whose frames are grey uint8 (H, W): an MJPG file's luma decoded alone,
    any other codec's BGR converted (module docstring).  ``luma`` says which after
    ``open()``; ``damaged`` lists the frames whose packet was not a decodable JPEG (each is
    handed on blank, and counted)."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        super().__init__(path)
        self.luma = False
        self.damaged: list[int] = []
        self._last: np.ndarray | None = None

    def open(self) -> None:
        cv2 = _cv2()
        self.luma, self.damaged = False, []
        super().open()               # the checks, the header, the first frame (grey, by _grab)
        first = self._pending
        raw = cv2.VideoCapture(str(self.path), cv2.CAP_FFMPEG)
        ok = raw.isOpened() and raw.set(cv2.CAP_PROP_FORMAT, -1)   # the demuxer's packets
        ok, packet = raw.read() if ok else (False, None)
        grey = self._luma(packet) if ok else None
        if grey is not None and first is not None and grey.shape == first.shape:
            self._cap.release()
            self._cap, self._pending, self.luma, self._last = raw, grey, True, grey
        else:
            raw.release()

    @staticmethod
    def _luma(packet: np.ndarray | None) -> np.ndarray | None:
        """The grey image of one MJPG packet (None when it is not a decodable JPEG)."""
        if packet is None or packet.size < 4:
            return None
        data = packet.reshape(-1)
        if data[0] != 0xFF or data[1] != 0xD8:   # no JPEG start-of-image marker
            return None
        return _cv2().imdecode(data, _cv2().IMREAD_GRAYSCALE)

    def _grab(self) -> np.ndarray | None:
        cv2 = _cv2()
        if not self.luma:
            image = super()._grab()
            return None if image is None else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        ok, packet = self._cap.read()
        if not ok or packet is None:
            return None
        grey = self._luma(packet)
        if grey is None:                 # counted, and the frame is blank (no face in it)
            self.damaged.append(self._index)
            grey = np.zeros_like(self._last)
        self._last = grey
        return grey


def is_landmark_file(path: str | os.PathLike) -> bool:
    return Path(path).suffix.lower() in LANDMARK_SUFFIXES and Path(path).is_file()


class LandmarkSource:
    """Landmarks per frame from a video/folder (through a tracker) or a landmark file.

    ``decode``: "auto" (grey frames for a tracker that works on grey, module docstring),
    "luma" (the same, insisting), "bgr" (colour frames, decoded by OpenCV).

    ``len()`` is the number of frames when known (0 otherwise); iterating yields
    ``(i, t, landmarks or None, frame image or None)``.  ``tracker_stats`` is the
    tracker's summary after iterating (None for landmark files).
    """

    def __init__(self, path: str | os.PathLike, tracker: str = "dlib",
                 tracker_options: Any = None, decode: str = "auto") -> None:
        from faced.errors import ConfigError
        if decode not in DECODES:
            raise ConfigError("decode", decode, "one of " + ", ".join(DECODES))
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
            from faced.devices import trackers
            from faced.devices.camera import open_input
            self._input = open_input(self.path)
            grey = trackers.tracker_class(tracker).accepts_grey
            if decode == "luma" and not grey:
                raise ConfigError("decode", decode, f"auto or bgr: the {tracker} tracker needs colour frames")
            if isinstance(self._input, VideoFileInput) and grey and decode != "bgr":
                self._input = LumaVideoInput(self.path)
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
        options = self.tracker_options
        if self.tracker_name == "dlib" and isinstance(src, ImageFolderInput) and \
                (options is None or isinstance(options, dict)):
            options = {"stills": True, **(options or {})}    # each image is a still: every width
        try:
            tracker = trackers.create(self.tracker_name, options)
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
            damaged = getattr(src, "damaged", None)
            if damaged:
                self.errors.append(f"{self.path}: {len(damaged)} frames were not decodable JPEG packets "
                                   f"(damaged MJPG; first: frame {damaged[0]}) and were processed as blank")
            if isinstance(src, VideoFileInput) and src.truncated:
                self.errors.append(f"{self.path}: ended after {src.frames_read} of the "
                                   f"{src.expected_frames} frames its header announces (truncated?)")

    def close(self) -> None:
        if self._input is not None:
            self._input.close()
