"""Frame inputs: webcams (V4L2), video files, image folders and network streams, behind
one interface, plus a capture thread that keeps only the newest frame.

The seam is the frame: every input yields :class:`Frame` objects (a BGR ``uint8``
image, its index, its media time and its capture time).  Trackers and the webcam
source consume frames and never see the device, so tests drive the same code path with
real video files.

* :func:`open_input` turns a spec (``0``, ``"/dev/video2"``, ``"clip.mp4"``, a folder, an
  ``rtsp://``/``http://`` URL) into a :class:`FrameInput`; bad specs raise
  :class:`FrameInputError` naming the value and what is allowed.
* :class:`LatestFrameGrabber` runs an input on its own thread, keeps the newest frame
  only (older unread frames are dropped and counted), retries a missing or vanished
  device with exponential backoff and reports its state through a callback.
* :func:`list_cameras` finds V4L2 capture devices without opening them for streaming
  (a non-blocking open and one ``VIDIOC_QUERYCAP`` ioctl per node; never hangs).

OpenCV is imported lazily, inside the functions that open inputs.
"""

from __future__ import annotations

import errno
import fcntl
import glob
import logging
import os
import re
import struct
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from faced.errors import DeviceError

log = logging.getLogger("faced.camera")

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
            "OpenCV is not installed: frame inputs need opencv-python-headless "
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
        if self._pending is not None:
            image, self._pending = self._pending, None
        else:
            image = self._grab()
        if image is None:
            # Containers whose count is an estimate can be off by a frame or two.
            if self.expected_frames and self._index < self.expected_frames - 2:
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


class _SingleImageInput(ImageFolderInput):
    """One image file as a one-frame input."""

    def open(self) -> None:
        if not self.path.is_file():
            raise FrameInputError(f"image {self.path} does not exist")
        self.files = [self.path]
        self._index = 0


# ---- the capture thread -------------------------------------------------------------------

StateCallback = Callable[[str, str], None]


@dataclass
class GrabberStats:
    """Counters of a :class:`LatestFrameGrabber` (read under its lock)."""

    frames: int = 0          # frames captured
    dropped: int = 0         # frames replaced before anyone took them
    errors: int = 0          # failed opens and reads (each retried)
    bad_frames: int = 0      # frames that could not be decoded (skipped)
    reconnects: int = 0      # successful opens after the first
    loops: int = 0           # passes over a looping file
    fps: float = 0.0         # measured capture rate (exponential average)
    extra: dict = field(default_factory=dict)


class LatestFrameGrabber:
    """Runs a :class:`FrameInput` on its own thread and keeps only the newest frame.

    ``factory()`` builds a fresh input for each (re)open.  States reported through
    ``on_state(state, message)``: ``"opening"``, ``"ok"``, ``"waiting"`` (missing or
    vanished; retried after ``retry_min_s`` doubling up to ``retry_max_s``), ``"ended"``
    (a file or folder reached its end and ``loop`` is off).

    ``realtime``: for files and folders, deliver frames at the input's own frame rate
    (as a camera would) instead of as fast as they decode; ``speed`` scales that rate.
    Consumers call :meth:`latest` (never blocks) or :meth:`wait` (blocks up to a timeout
    for a frame newer than the one they had).  ``drop=False`` (for files: process every
    frame) makes the capture thread wait until the consumer took the previous frame
    instead of replacing it; never use it with a live camera.
    """

    def __init__(self, factory: Callable[[], FrameInput], *, loop: bool = False,
                 realtime: bool = True, speed: float = 1.0, retry_min_s: float = 0.5,
                 retry_max_s: float = 8.0, on_state: StateCallback | None = None,
                 name: str = "capture", drop: bool = True) -> None:
        self._factory = factory
        self.drop = drop
        self.loop = loop
        self.realtime = realtime
        self.speed = speed
        self.retry_min_s, self.retry_max_s = retry_min_s, retry_max_s
        self._on_state = on_state or (lambda state, message: None)
        self._cond = threading.Condition()
        self._frame: Frame | None = None
        self._taken = True
        self._seq = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.stats = GrabberStats()
        self.state = "stopped"
        self.message = ""
        self.input_info: dict[str, Any] = {}
        self._name = name

    # ---- control --------------------------------------------------------------------------
    def start(self) -> None:
        """Start the capture thread (once; a stopped grabber stays stopped)."""
        with self._cond:
            if self._thread is not None or self._stop.is_set():
                return
            self._thread = threading.Thread(target=self._run, name=self._name, daemon=True)
            self._thread.start()

    def stop(self, timeout: float = 5.0) -> None:
        """Stop and join the capture thread (the input is closed by it).  Idempotent."""
        with self._cond:
            self._stop.set()
            self._cond.notify_all()
            thread, self._thread = self._thread, None
        if thread is not None:
            thread.join(timeout)

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    # ---- consumers --------------------------------------------------------------------------
    def latest(self) -> tuple[int, Frame | None]:
        """(sequence number, newest frame or None); never blocks."""
        with self._cond:
            self._taken = True
            return self._seq, self._frame

    def wait(self, after_seq: int, timeout: float) -> tuple[int, Frame | None]:
        """Block until a frame newer than ``after_seq`` exists (or ``timeout`` passes, or
        the grabber ends); returns (sequence, frame) - the frame is None on time-out."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while self._seq <= after_seq and not self._stop.is_set() and self.state != "ended":
                left = deadline - time.monotonic()
                if left <= 0:
                    return self._seq, None
                self._cond.wait(left)
            if self._seq <= after_seq:
                return self._seq, None
            self._taken = True
            return self._seq, self._frame

    # ---- the thread -------------------------------------------------------------------------
    def _set_state(self, state: str, message: str = "") -> None:
        changed = (state, message) != (self.state, self.message)
        with self._cond:
            self.state, self.message = state, message
            self._cond.notify_all()
        if changed:
            self._on_state(state, message)

    @property
    def _retry_note(self) -> str:
        return f"retrying every {self.retry_min_s:g}-{self.retry_max_s:g} s"

    def _publish(self, frame: Frame) -> None:
        with self._cond:
            if not self.drop:       # lossless: wait until the consumer took the last frame
                while not self._taken and not self._stop.is_set():
                    self._cond.wait(0.1)
            if not self._taken:
                self.stats.dropped += 1
            self._frame, self._taken = frame, False
            self._seq += 1
            self.stats.frames += 1
            self._cond.notify_all()

    def _run(self) -> None:
        delay = self.retry_min_s
        opened_once = False
        while not self._stop.is_set():
            if self.state not in ("waiting",):
                self._set_state("opening", "")
            try:
                source = self._factory()
                source.open()
            except FrameInputError as err:
                self.stats.errors += 1
                self._set_state("waiting", f"{err}; {self._retry_note}")
                if self._stop.wait(delay):
                    break
                delay = min(self.retry_max_s, delay * 2)
                continue
            except Exception as err:  # noqa: BLE001 - any open failure is retried, not fatal
                self.stats.errors += 1
                self._set_state("waiting", f"{type(err).__name__}: {err}; {self._retry_note}")
                if self._stop.wait(delay):
                    break
                delay = min(self.retry_max_s, delay * 2)
                continue
            if opened_once:
                self.stats.reconnects += 1
            opened_once = True
            self.input_info = source.info()
            self._set_state("ok", source.description)
            try:
                outcome = self._pump(source)
            finally:
                source.close()
            if outcome == "vanished":
                self.stats.errors += 1
                if self._stop.wait(delay):
                    break
                delay = min(self.retry_max_s, delay * 2)
                continue
            delay = self.retry_min_s
            if outcome == "ended":
                if self.loop and not self._stop.is_set():
                    self.stats.loops += 1
                    continue
                break
        if self.state != "ended":
            self._set_state("stopped", "")

    def _pump(self, source: FrameInput) -> str:
        """Read frames until the input ends ("ended"), fails ("vanished") or we stop."""
        pace = (not source.live) and self.realtime and source.fps > 0
        period = 1.0 / (source.fps * self.speed) if pace else 0.0
        next_due = time.monotonic()
        last_t = None
        bad_run = 0
        while not self._stop.is_set():
            try:
                frame = source.read()
            except FrameInputError as err:
                if source.live:
                    self._set_state("waiting", f"{err}; {self._retry_note}")
                    return "vanished"
                self.stats.bad_frames += 1
                bad_run += 1
                if bad_run > 30:
                    self._set_state("waiting", f"{err} (30 bad frames in a row)")
                    return "vanished"
                continue
            bad_run = 0
            if frame is None:
                truncated = getattr(source, "truncated", False)
                read = getattr(source, "frames_read", None)
                expected = source.info().get("frames")
                if truncated:
                    self.stats.extra["truncated"] = (f"{source.description} ended after {read} of "
                                                     f"{expected} frames (truncated?)")
                if not self.loop:
                    note = self.stats.extra.get("truncated", "")
                    self._set_state("ended", f"{source.description} ended"
                                    + (f": {note}" if note else ""))
                return "ended"
            if pace:
                now = time.monotonic()
                if next_due > now:
                    if self._stop.wait(next_due - now):
                        return "stopped"
                next_due = max(next_due + period, time.monotonic() - period)
                frame = Frame(frame.image, frame.index, frame.pts, time.monotonic(),
                              self.stats.loops)
            elif self.stats.loops:
                frame = Frame(frame.image, frame.index, frame.pts, frame.t, self.stats.loops)
            if last_t is not None and frame.t > last_t:
                inst = 1.0 / (frame.t - last_t)
                self.stats.fps = inst if self.stats.fps == 0 else 0.9 * self.stats.fps + 0.1 * inst
            last_t = frame.t
            self._publish(frame)
        return "stopped"


# ---- discovering cameras ----------------------------------------------------------------

#: VIDIOC_QUERYCAP = _IOR('V', 0, struct v4l2_capability) (104 bytes).
VIDIOC_QUERYCAP = 0x80685600
_QUERYCAP = struct.Struct("<16s32s32sIII12x")
V4L2_CAP_VIDEO_CAPTURE = 0x00000001
V4L2_CAP_VIDEO_CAPTURE_MPLANE = 0x00001000
V4L2_CAP_DEVICE_CAPS = 0x80000000


def parse_querycap(raw: bytes) -> dict[str, Any]:
    """Decode a ``struct v4l2_capability`` (104 bytes) into driver, card, bus, version,
    capabilities, device_caps and ``capture`` (the node delivers video frames)."""
    if len(raw) < _QUERYCAP.size:
        raise DeviceError(f"v4l2_capability must be {_QUERYCAP.size} bytes, got {len(raw)}")
    driver, card, bus, version, caps, dev_caps = _QUERYCAP.unpack_from(raw)
    effective = dev_caps if caps & V4L2_CAP_DEVICE_CAPS else caps

    def text(b: bytes) -> str:
        return b.split(b"\0", 1)[0].decode("utf-8", "replace")

    return {
        "driver": text(driver), "card": text(card), "bus": text(bus),
        "version": f"{version >> 16}.{(version >> 8) & 0xFF}.{version & 0xFF}",
        "capabilities": caps, "device_caps": dev_caps,
        "capture": bool(effective & (V4L2_CAP_VIDEO_CAPTURE | V4L2_CAP_VIDEO_CAPTURE_MPLANE)),
    }


def query_device(path: str) -> dict[str, Any]:
    """``{"path", "name", "capture", "driver", ...}`` for one /dev/video node, or with an
    ``"error"`` key when it cannot be queried.  Opens non-blocking; never streams."""
    info: dict[str, Any] = {"path": path, "name": "", "capture": False}
    node = os.path.basename(path)
    try:
        info["name"] = Path(f"/sys/class/video4linux/{node}/name").read_text().strip()
    except OSError:
        pass
    try:
        fd = os.open(path, os.O_RDWR | os.O_NONBLOCK)
    except OSError as err:
        info["error"] = f"{err.strerror} ({errno.errorcode.get(err.errno, err.errno)})"
        return info
    try:
        buf = bytearray(_QUERYCAP.size)
        fcntl.ioctl(fd, VIDIOC_QUERYCAP, buf, True)
        info.update(parse_querycap(bytes(buf)))
        info["name"] = info["name"] or info["card"]
    except OSError as err:
        info["error"] = f"VIDIOC_QUERYCAP failed: {err.strerror} (not a V4L2 device?)"
    finally:
        os.close(fd)
    return info


def list_cameras(pattern: str = "/dev/video*") -> list[dict[str, Any]]:
    """Every V4L2 node matching ``pattern`` with what :func:`query_device` says, in
    number order.  Capture devices have ``capture`` True (the metadata nodes that
    UVC cameras also create do not)."""
    nodes = sorted(glob.glob(pattern), key=lambda p: _natural_key(Path(p)))
    return [query_device(p) for p in nodes]


def first_camera(pattern: str = "/dev/video*") -> str | None:
    """The path of the first capture-capable camera, or None."""
    for cam in list_cameras(pattern):
        if cam.get("capture"):
            return cam["path"]
    return None
