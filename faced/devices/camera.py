"""Frame inputs behind one interface: webcams (V4L2), network streams, and (from
:mod:`faced.devices.frames`) video files and image folders; plus, re-exported so there
is one place to import from, the capture thread (:mod:`faced.devices.grabber`) and
camera discovery (:mod:`faced.devices.v4l2`).

* :func:`open_input` turns a spec (``0``, ``"/dev/video2"``, ``"clip.mp4"``, a folder, an
  ``rtsp://``/``http://`` URL) into a :class:`FrameInput`; bad specs raise
  :class:`FrameInputError` naming the value and what is allowed.
* :class:`LatestFrameGrabber` runs an input on its own thread, keeps the newest frame
  only (older unread frames are dropped and counted), retries a missing or vanished
  device with exponential backoff and reports its state through a callback.
* :func:`list_cameras` finds V4L2 capture devices without opening them for streaming.

OpenCV is imported lazily, inside the functions that open inputs.
"""

from __future__ import annotations

import os
import re
import time
from pathlib import Path
from typing import Any

from faced.devices.frames import (
    IMAGE_EXTENSIONS,
    STREAM_SCHEMES,
    VIDEO_EXTENSIONS,
    Frame,
    FrameInput,
    FrameInputError,
    ImageFolderInput,
    VideoFileInput,
    _CaptureInput,
    _cv2,
    _SingleImageInput,
)
from faced.devices.grabber import GrabberStats, LatestFrameGrabber, StateCallback
from faced.devices.v4l2 import first_camera, list_cameras, parse_querycap, query_device

__all__ = ["IMAGE_EXTENSIONS", "STREAM_SCHEMES", "VIDEO_EXTENSIONS", "CameraInput", "Frame", "FrameInput",
           "FrameInputError", "GrabberStats", "ImageFolderInput", "LatestFrameGrabber", "StateCallback",
           "StreamInput", "VideoFileInput", "first_camera", "list_cameras", "open_input", "parse_querycap",
           "query_device"]

class CameraInput(_CaptureInput):
    """A V4L2 webcam through OpenCV's CAP_V4L2 backend.

    ``device``: an index (``0`` is ``/dev/video0``) or a device path.  ``width``,
    ``height``, ``fps`` are requests (0 keeps the camera's default); ``mjpg`` asks for
    the MJPG pixel format, which most USB cameras need for 30 fps at 640x480 and more (a
    camera that does not offer it keeps its own format).
    """

    live = True

    def __init__(self, device: int | str, width: int = 640, height: int = 480,
                 fps: float = 30.0, mjpg: bool = True) -> None:
        super().__init__()
        self.device = device
        self.width, self.height, self.req_fps, self.mjpg = width, height, fps, mjpg
        self.description = device if isinstance(device, str) else f"/dev/video{device}"
        self.fourcc = ""
        self._t0 = 0.0

    def open(self) -> None:
        cv2 = _cv2()
        path = self.description
        if not os.path.exists(path):
            raise FrameInputError(f"no camera at {path} (the device node does not exist)")
        if not os.access(path, os.R_OK | os.W_OK):
            raise FrameInputError(f"camera {path} is not accessible to this user "
                                  "(add the user to the 'video' group)")
        cap = cv2.VideoCapture(self.device, cv2.CAP_V4L2)
        if not cap.isOpened():
            cap.release()
            raise FrameInputError(f"camera {path} could not be opened (busy, or not a "
                                  "capture device)")
        if self.mjpg:
            cap.set(cv2.CAP_PROP_FOURCC, cv2.VideoWriter.fourcc(*"MJPG"))
        if self.width:
            cap.set(cv2.CAP_PROP_FRAME_WIDTH, self.width)
        if self.height:
            cap.set(cv2.CAP_PROP_FRAME_HEIGHT, self.height)
        if self.req_fps:
            cap.set(cv2.CAP_PROP_FPS, self.req_fps)
        cap.set(cv2.CAP_PROP_BUFFERSIZE, 1)
        code = int(cap.get(cv2.CAP_PROP_FOURCC))
        self.fourcc = "".join(chr((code >> (8 * i)) & 0xFF) for i in range(4)).strip("\0")
        self._fps = float(cap.get(cv2.CAP_PROP_FPS) or 0.0)
        self._cap, self._index, self._t0 = cap, 0, time.monotonic()

    def read(self) -> Frame:
        if self._cap is None:
            raise FrameInputError(f"camera {self.description} is not open")
        image = self._grab()
        now = time.monotonic()
        if image is None:
            raise FrameInputError(f"camera {self.description} stopped delivering frames "
                                  "(unplugged?)")
        frame = Frame(image, self._index, now - self._t0, now)
        self._index += 1
        return frame

    def info(self) -> dict[str, Any]:
        return {**super().info(), "fourcc": self.fourcc,
                "requested": [self.width, self.height, self.req_fps]}


class StreamInput(_CaptureInput):
    """A network stream OpenCV's FFmpeg backend can open (rtsp, http(s) MJPEG, udp ...).

    Opening and reading are bounded by ``timeout_s`` so a dead server never hangs the
    capture thread; a stream that stops raises :class:`FrameInputError` (retried by the
    grabber).
    """

    live = True

    def __init__(self, url: str, timeout_s: float = 5.0) -> None:
        super().__init__()
        self.url = url
        self.timeout_s = timeout_s
        self.description = _redact(url)
        self._t0 = 0.0

    def open(self) -> None:
        cv2 = _cv2()
        ms = int(self.timeout_s * 1000)
        params = [cv2.CAP_PROP_OPEN_TIMEOUT_MSEC, ms, cv2.CAP_PROP_READ_TIMEOUT_MSEC, ms]
        cap = cv2.VideoCapture(self.url, cv2.CAP_FFMPEG, params)
        if not cap.isOpened():
            cap.release()
            raise FrameInputError(f"stream {self.description} could not be opened "
                                  f"(unreachable or not a video stream; timeout {self.timeout_s} s)")
        self._cap, self._index, self._t0 = cap, 0, time.monotonic()
        self._fps = float(cap.get(cv2.CAP_PROP_FPS) or 0.0)

    def read(self) -> Frame:
        if self._cap is None:
            raise FrameInputError(f"stream {self.description} is not open")
        image = self._grab()
        now = time.monotonic()
        if image is None:
            raise FrameInputError(f"stream {self.description} stopped delivering frames")
        frame = Frame(image, self._index, now - self._t0, now)
        self._index += 1
        return frame


def _redact(url: str) -> str:
    """A URL without its password, for logs and health."""
    return re.sub(r"//([^:/@]+):[^@/]*@", r"//\1:***@", url)


def open_input(spec: int | str | os.PathLike[str], *, width: int = 640, height: int = 480,
               fps: float = 30.0, mjpg: bool = True, timeout_s: float = 5.0) -> FrameInput:
    """The :class:`FrameInput` for ``spec`` (not yet opened).

    ``spec``: a camera index (int or digits), ``/dev/videoN`` (or any path under /dev),
    a URL (``rtsp://``, ``http://``...), a folder of images, or a video file (by
    extension, see :data:`VIDEO_EXTENSIONS`).  A single image file counts as a folder
    of one.  Anything else raises :class:`FrameInputError` saying what is allowed.
    """
    if isinstance(spec, int) or (isinstance(spec, str) and spec.strip().isdigit()):
        return CameraInput(int(spec), width, height, fps, mjpg)
    text = os.fspath(spec).strip()
    if not text:
        raise FrameInputError("empty input: give a camera index or /dev/videoN, a video "
                              "file, an image folder or a stream URL")
    m = re.match(r"^([a-zA-Z][a-zA-Z0-9+.-]*)://", text)
    if m:
        scheme = m.group(1).lower()
        if scheme == "file":
            return open_input(text[len("file://"):], width=width, height=height, fps=fps)
        if scheme not in STREAM_SCHEMES:
            raise FrameInputError(f"unknown stream scheme {scheme!r} in {_redact(text)!r}; "
                                  "allowed: " + ", ".join(STREAM_SCHEMES))
        return StreamInput(text, timeout_s)
    if text.startswith("/dev/"):
        return CameraInput(text, width, height, fps, mjpg)
    path = Path(text).expanduser()
    if path.is_dir():
        return ImageFolderInput(path, fps)
    suffix = path.suffix.lower()
    if suffix in VIDEO_EXTENSIONS:
        return VideoFileInput(path)
    if suffix in IMAGE_EXTENSIONS:
        return _SingleImageInput(path, fps)
    if not path.exists():
        raise FrameInputError(f"input {text!r} does not exist (a camera index, /dev/videoN, "
                              "a video file, an image folder or a stream URL)")
    raise FrameInputError(
        f"unknown file type {suffix or '(no extension)'!r} for input {text!r}; allowed video "
        "files: " + " ".join(VIDEO_EXTENSIONS) + "; images: " + " ".join(IMAGE_EXTENSIONS))
