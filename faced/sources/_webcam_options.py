"""The webcam source's options (``[sources.webcam]``), apart from the source's threads.

Adapter module: the schema, the trackers' option classes and the retargeting options.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

from faced.devices.trackers.dlib import DlibOptions
from faced.devices.trackers.mediapipe import MediaPipeOptions
from faced.devices.trackers.replay import ReplayOptions
from faced.errors import ConfigError
from faced.retarget.options import RetargetOptions
from faced.schema import opt

__all__ = ["WebcamOptions"]


@dataclass(frozen=True)
class WebcamOptions:
    """Options of the webcam source (``[sources.webcam]``)."""

    device: int | str = opt("auto", "camera: 'auto' (the first V4L2 capture device), an index ('0') or a "
                              "path ('/dev/video2'); ignored when video is set (a video file goes there)")
    video: str = opt("", "instead of a camera: a video file, an image folder or a stream URL "
                         "(rtsp://, http://...); faced run --video FILE sets it")
    loop: bool = opt(False, "video: start again at the end (faced run --loop)")
    realtime: bool = opt(True, "video/folder: deliver frames at their own frame rate, like a camera")
    speed: float = opt(1.0, "video/folder with realtime: playback speed factor", min=0.01, max=100.0)
    every_frame: bool = opt(False, "video/folder: process every frame, even when tracking is slower "
                                   "than the frame rate (playback slows down instead of skipping)")
    folder_fps: float = opt(30.0, "image folder: frames per second", min=0.1, max=1000.0)
    width: int = opt(640, "camera: requested frame width (0: the camera's default)", min=0, max=8192)
    height: int = opt(480, "camera: requested frame height (0: the camera's default)", min=0, max=8192)
    fps: float = opt(30.0, "camera: requested frame rate (0: the camera's default)", min=0.0, max=1000.0)
    mjpg: bool = opt(True, "camera: ask for MJPG (needed by most USB cameras above 640x480 or 15 fps)")
    stream_timeout_s: float = opt(5.0, "stream: open/read timeout", min=0.1, max=120.0)
    retry_min_s: float = opt(1.0, "first retry delay when the camera is missing or vanished", min=0.05, max=600.0)
    retry_max_s: float = opt(8.0, "longest retry delay (the delay doubles up to it)", min=0.05, max=3600.0)
    tracker: Literal["dlib", "mediapipe", "replay"] = opt(
        "dlib", "face tracker: dlib (default), mediapipe (optional extra), replay (landmark file)")
    dlib: DlibOptions = opt(DlibOptions(), "dlib tracker options (model path, detection scales ...)")
    mediapipe: MediaPipeOptions = opt(MediaPipeOptions(), "mediapipe tracker options (model path ...)")
    replay: ReplayOptions = opt(ReplayOptions(), "replay tracker options (landmark file path)")
    retarget: RetargetOptions = opt(RetargetOptions(), "landmarks -> weights pipeline (neutral file, "
                                                      "filters, pose, gaze, mapping)")
    record: str = opt("", "write the tracked landmarks to this faced JSONL file (replayable)")

    def __post_init__(self) -> None:
        if self.retry_max_s < self.retry_min_s:
            raise ConfigError("retry_max_s", self.retry_max_s, f"a number >= retry_min_s ({self.retry_min_s})")
        d = str(self.device).strip()
        if isinstance(self.device, int) and self.device < 0:
            raise ConfigError("device", self.device, "a camera index >= 0, 'auto' or a device path")
        if self.video == "" and not (d == "auto" or d.isdigit() or d.startswith("/")):
            raise ConfigError("device", self.device, "'auto', a camera index ('0') or a device path ('/dev/video0'); "
                              f"a video file, image folder or stream URL goes in video (video = {d!r}, or "
                              "faced run --video FILE)")

    def tracker_options(self) -> Any:
        return {"dlib": self.dlib, "mediapipe": self.mediapipe, "replay": self.replay}[self.tracker]
