"""A video file drives the live daemon (a real ``faced run`` process): a ZeroMQ
subscriber sees the face channels move; a missing camera never stops the daemon."""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pytest

from faced.testing import DaemonProcess

pytestmark = pytest.mark.slow


def webcam_toml(tmp_path: Path, **keys: object) -> str:
    lines = ["[sources.webcam]"] + [f"{k} = {json.dumps(v)}" for k, v in keys.items()]
    lines += ["[sources.webcam.retarget.neutral]", f"path = {json.dumps(str(tmp_path / 'neutral.npz'))}",
              "load_at_start = false", "save_on_capture = false"]
    return "\n".join(lines) + "\n"


def test_video_drives_the_live_daemon(tmp_path: Path, carphone: Path) -> None:
    """``faced run --video FILE --loop`` (the flags set sources.webcam.video and loop)."""
    extra = webcam_toml(tmp_path)
    with DaemonProcess(extra=extra, disable=("idle",), args=("--video", str(carphone), "--loop")) as d:
        frames = []
        with d.subscriber(topics=("frame",)) as sub:
            # Until the 4 s clip has looped twice (the state, not a fixed time: start-up is
            # slow under load); the deadline only bounds a broken run.
            deadline = time.monotonic() + 60
            next_check = 0.0
            while time.monotonic() < deadline:
                f = sub.next_frame(timeout=1.0)
                if f is not None:
                    frames.append(f)
                if time.monotonic() >= next_check:
                    next_check = time.monotonic() + 1.0
                    cam = d.ctl("status")["status"]["sources"]["webcam"].get("camera", {})
                    if cam.get("loops", 0) >= 2 and len(frames) > 150:
                        break
        reply = d.ctl("calibrate")
        status = d.ctl("status")
    driven = [f for f in frames if (f.get("sources", {}).get("regions", {}).get("jaw") == "webcam")]
    assert len(driven) > 100, f"webcam drove {len(driven)} of {len(frames)} frames"
    jaw = np.array([f["weights"]["jawOpen"] for f in driven])
    assert jaw.max() - jaw.min() > 0.1                        # the man talks
    yaw = np.array([f["head"]["yaw"] for f in driven])
    assert np.ptp(yaw) > 0.5                                  # and moves his head
    ex = driven[-1]["extra"]["webcam"]
    assert ex["face"] and ex["calibrated"] and "AU27" in ex["aus"]
    assert reply.get("ok"), reply
    assert reply["calibrated"]["webcam"] == {"calibrating": True, "frames": 20}
    src = status["status"]["sources"]["webcam"]
    assert src["state"] == "ok" and src["face_ratio"] > 0.8
    assert src["camera"]["loops"] >= 2                        # --loop works


def test_missing_camera_keeps_the_daemon_publishing(tmp_path: Path) -> None:
    extra = webcam_toml(tmp_path, device="/dev/video-faced-none", retry_min_s=0.2, retry_max_s=0.5)
    with DaemonProcess(extra=extra) as d:
        with d.subscriber(topics=("frame",)) as sub:
            got = [sub.next_frame(timeout=1.0) for _ in range(30)]
        # The source reports "opening the camera" until its capture thread has tried once
        # (slow under load): wait for that state rather than sleeping a fixed time.
        deadline = time.monotonic() + 30.0
        while True:
            src = d.ctl("status")["status"]["sources"]["webcam"]
            if "no camera at" in src["message"] or time.monotonic() > deadline:
                break
            time.sleep(0.1)
        assert d.proc.poll() is None
    assert sum(f is not None for f in got) == 30
    assert src["state"] == "waiting", src
    assert "no camera at /dev/video-faced-none" in src["message"]
    assert "retrying" in src["message"]


def test_the_status_says_what_the_webcam_sees(tmp_path: Path, two_faces_side_by_side) -> None:
    """A looping video of two real faces side by side (2 s), then black frames (1 s): the
    daemon's status says, as it plays, "2 faces, following one" and "no face (dark
    frames)", with the causes counted since the previous report."""
    import cv2
    video = tmp_path / "two_then_black.avi"
    out = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 30, (704, 288))
    for f in two_faces_side_by_side[:60] + [np.zeros_like(two_faces_side_by_side[0])] * 30:
        out.write(f)
    out.release()
    seen: dict[str, dict] = {}
    with DaemonProcess(extra=webcam_toml(tmp_path), disable=("idle",), args=("--video", str(video), "--loop")) as d:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and len(seen) < 2:
            sees = d.ctl("status")["status"]["sources"]["webcam"].get("sees")
            if sees and sees["text"] in ("2 faces, following one", "no face (dark frames)"):
                seen.setdefault(sees["text"], sees)
            time.sleep(0.05)
        assert d.proc.poll() is None
    assert set(seen) == {"2 faces, following one", "no face (dark frames)"}, seen
    dark = seen["no face (dark frames)"]
    assert not dark["face"] and dark["faces"] == 0 and dark["note"] == "no face"
    assert dark["recent"]["dark_frames"] >= 1 and dark["recent"]["no_face"] >= 1
    two = seen["2 faces, following one"]
    assert two["face"] and two["faces"] == 2 and two["recent"].get("several_faces", 0) >= 1
