"""Frames and the inputs that read them from files: the seam between devices and trackers.

Every input yields :class:`Frame` objects (a BGR ``uint8`` image, its index, its media
time and its capture time); trackers and the webcam source consume frames and never see
the device, so tests drive the same code path with real video files.  This module holds
the :class:`FrameInput` interface and the file inputs (:class:`VideoFileInput`,
:class:`ImageFolderInput`); live inputs (cameras, streams) and :func:`open_input` are in
:mod:`faced.devices.camera`.

OpenCV is imported lazily, inside the functions that open inputs.
"""

from __future__ import annotations

import os
import re
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from faced.errors import DeviceError

__all__ = ["IMAGE_EXTENSIONS", "STREAM_SCHEMES", "VIDEO_EXTENSIONS", "Frame", "FrameInput",
           "FrameInputError", "ImageFolderInput", "VideoFileInput"]

VIDEO_EXTENSIONS = (".mp4", ".m4v", ".mov", ".avi", ".mkv", ".webm", ".mpg", ".mpeg",
                    ".wmv", ".flv", ".ts", ".mts", ".3gp", ".ogv", ".y4m", ".mjpeg", ".mjpg")
IMAGE_EXTENSIONS = (".png", ".jpg", ".jpeg", ".bmp", ".ppm", ".pgm", ".pnm", ".tif", ".tiff",
                    ".webp")
STREAM_SCHEMES = ("rtsp", "rtsps", "rtmp", "http", "https", "udp", "tcp", "srt")


class FrameInputError(DeviceError):
    """An input cannot be opened or read: missing, unknown type, corrupt, truncated."""


@dataclass(frozen=True, slots=True)
class Frame:
    """One captured image.

    ``image``: BGR ``uint8`` array (H, W, 3).  ``index``: 0-based frame number in the
    input (it restarts at 0 when a file loops; ``loop`` counts the passes).  ``pts``:
    media time in seconds (the video position, or index / fps for cameras and folders).
    ``t``: ``time.monotonic()`` when the frame was captured.
    """

    image: np.ndarray
    index: int
    pts: float
    t: float
    loop: int = 0


# ---- inputs -----------------------------------------------------------------------------

class FrameInput:
    """A source of frames.  ``open()`` then ``read()`` until it returns None (the end of
    a file; a live input never ends but raises :class:`FrameInputError` when the device
    vanishes), then ``close()``.  ``live`` says whether frames arrive at the device's own
    pace (camera, stream) or as fast as they are read (file, folder)."""

    live: bool = False
    description: str = "?"

    def open(self) -> None:
        raise NotImplementedError

    def read(self) -> Frame | None:
        raise NotImplementedError

    def close(self) -> None:
        pass

    @property
    def fps(self) -> float:
        """Nominal frame rate (0 when unknown)."""
        return 0.0

    def info(self) -> dict[str, Any]:
        """What the input is (for health and ``faced devices``)."""
        return {"input": self.description, "live": self.live, "fps": self.fps}

    def frames(self) -> Iterator[Frame]:
        """Iterate every frame (opens and closes the input)."""
        self.open()
        try:
            while (frame := self.read()) is not None:
                yield frame
        finally:
            self.close()

    def __enter__(self) -> FrameInput:
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _cv2() -> Any:
    try:
        import cv2
    except ImportError as err:  # pragma: no cover - depends on the installation
        raise FrameInputError(
            "OpenCV is not installed: frame inputs need opencv-contrib-python-headless "
            "(pip install -r requirements/retarget.txt)") from err
    return cv2


class _CaptureInput(FrameInput):
    """Common code of the inputs read through cv2.VideoCapture."""

    def __init__(self) -> None:
        self._cap: Any = None
        self._index = 0
        self._fps = 0.0

    @property
    def fps(self) -> float:
        return self._fps

    def close(self) -> None:
        if self._cap is not None:
            self._cap.release()
            self._cap = None

    def _grab(self) -> np.ndarray | None:
        ok, image = self._cap.read()
        if not ok or image is None:
            return None
        return _as_bgr(image)


def _as_bgr(image: np.ndarray) -> np.ndarray:
    """Grey or BGRA images become BGR; anything else is returned as is."""
    if image.ndim == 2:
        return np.repeat(image[:, :, None], 3, axis=2)
    if image.shape[2] == 4:
        return np.ascontiguousarray(image[:, :, :3])
    return image


class VideoFileInput(_CaptureInput):
    """A video file decoded by OpenCV's FFmpeg backend.

    Emits every frame once, with ``pts`` from the file's timestamps.  A file that
    cannot be opened (corrupt, truncated before its index, not a video) raises
    :class:`FrameInputError` at ``open``; one that ends before the frame count its
    header announces is reported through ``truncated`` after the last frame.
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        super().__init__()
        self.path = Path(path)
        self.description = str(self.path)
        self.expected_frames = 0
        self.truncated = False

    def open(self) -> None:
        cv2 = _cv2()
        if not self.path.is_file():
            raise FrameInputError(f"video file {self.path} does not exist")
        if self.path.stat().st_size == 0:
            raise FrameInputError(f"video file {self.path} is empty")
        cap = cv2.VideoCapture(str(self.path), cv2.CAP_FFMPEG)
        if not cap.isOpened():
            cap.release()
            raise FrameInputError(
                f"video file {self.path} could not be decoded: corrupt, truncated or not "
                f"a video (OpenCV/FFmpeg could not open it)")
        self._cap, self._index, self.truncated = cap, 0, False
        self._fps = float(cap.get(cv2.CAP_PROP_FPS) or 0.0)
        if not 0.1 <= self._fps <= 1000:
            self._fps = 0.0
        self.expected_frames = max(0, int(cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0))
        first = self._grab()
        if first is None:
            self.close()
            raise FrameInputError(f"video file {self.path} has no decodable frame "
                                  "(corrupt or truncated)")
        self._pending: np.ndarray | None = first

    def read(self) -> Frame | None:
        if self._cap is None:
            raise FrameInputError(f"video file {self.path} is not open")
        cv2 = _cv2()
        image: np.ndarray | None
        if self._pending is not None:
            image, self._pending = self._pending, None
        else:
            image = self._grab()
        if image is None:
            # The header's count is its samples: containers whose count is an estimate are off by
            # a frame or two, and an MP4's edit list hides a few it holds (py-feat's no_face.mp4:
            # 98 samples, 95 frames shown).  A cut file misses far more.
            if self.expected_frames and self._index < self.expected_frames - max(2, self.expected_frames // 20):
                self.truncated = True
            return None
        # POS_MSEC is the timestamp of the frame just decoded; some containers lack it.
        msec = float(self._cap.get(cv2.CAP_PROP_POS_MSEC) or 0.0)
        if msec > 0 or self._index == 0:
            pts = msec / 1000.0
        else:
            pts = self._index / self._fps if self._fps else float(self._index)
        frame = Frame(image, self._index, pts, time.monotonic())
        self._index += 1
        return frame

    @property
    def frames_read(self) -> int:
        return self._index

    def info(self) -> dict[str, Any]:
        return {**super().info(), "frames": self.expected_frames, "truncated": self.truncated}


class ImageFolderInput(FrameInput):
    """The images of a folder in natural name order (``img2.png`` before ``img10.png``),
    at a nominal ``fps`` for their media times.  A file that cannot be decoded raises
    :class:`FrameInputError` naming it (the grabber counts it and goes on)."""

    def __init__(self, path: str | os.PathLike[str], fps: float = 30.0) -> None:
        self.path = Path(path)
        self.description = str(self.path)
        self._fps = fps
        self.files: list[Path] = []
        self._index = 0

    @property
    def fps(self) -> float:
        return self._fps

    def open(self) -> None:
        if not self.path.is_dir():
            raise FrameInputError(f"image folder {self.path} does not exist")
        files = [p for p in self.path.iterdir()
                 if p.is_file() and p.suffix.lower() in IMAGE_EXTENSIONS]
        if not files:
            raise FrameInputError(f"image folder {self.path} holds no images (allowed: "
                                  + " ".join(IMAGE_EXTENSIONS) + ")")
        self.files = sorted(files, key=_natural_key)
        self._index = 0

    def read(self) -> Frame | None:
        if self._index >= len(self.files):
            return None
        cv2 = _cv2()
        path = self.files[self._index]
        index = self._index
        self._index += 1
        image = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if image is None:
            raise FrameInputError(f"image {path} could not be decoded (corrupt or not an image)")
        return Frame(_as_bgr(image), index, index / self._fps if self._fps else float(index),
                     time.monotonic())

    def info(self) -> dict[str, Any]:
        return {**super().info(), "frames": len(self.files)}


def _natural_key(p: Path) -> list[Any]:
    return [int(s) if s.isdigit() else s.lower() for s in re.split(r"(\d+)", p.name)]


class _SingleImageInput(ImageFolderInput):
    """One image file as a one-frame input."""

    def open(self) -> None:
        if not self.path.is_file():
            raise FrameInputError(f"image {self.path} does not exist")
        self.files = [self.path]
        self._index = 0
