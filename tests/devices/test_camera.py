"""Frame inputs and the capture thread, driven by a real video (carphone) and files made
from it."""

from __future__ import annotations

import os
import threading
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

from faced.devices import camera
from faced.devices.camera import (CameraInput, FrameInputError, ImageFolderInput, LatestFrameGrabber,
                                  StreamInput, VideoFileInput, list_cameras, open_input, parse_querycap)
from support.wait import until


def test_video_file_yields_every_frame_with_timestamps(carphone: Path) -> None:
    frames = list(open_input(carphone).frames())
    assert len(frames) == 120
    assert frames[0].image.shape == (144, 176, 3) and frames[0].image.dtype == np.uint8
    assert [f.index for f in frames] == list(range(120))
    pts = np.array([f.pts for f in frames])
    assert pts[0] == 0.0 and np.all(np.diff(pts) > 0)
    assert np.diff(pts).mean() == pytest.approx(1 / 29.97, rel=1e-3)


def test_spec_dispatch(tmp_path: Path, carphone: Path) -> None:
    assert isinstance(open_input(0), CameraInput)
    assert isinstance(open_input("2"), CameraInput) and open_input("2").description == "/dev/video2"
    assert isinstance(open_input("/dev/video5"), CameraInput)
    assert isinstance(open_input("rtsp://user:secret@127.0.0.1:8554/cam"), StreamInput)
    assert "secret" not in open_input("rtsp://user:secret@127.0.0.1:8554/cam").description
    assert isinstance(open_input(str(carphone)), VideoFileInput)
    assert isinstance(open_input(str(tmp_path)), ImageFolderInput)


def test_unknown_file_type_and_missing_inputs_are_clear(tmp_path: Path) -> None:
    odd = tmp_path / "notes.xyz"
    odd.write_text("hello")
    with pytest.raises(FrameInputError, match=r"unknown file type '.xyz'.*allowed video files: .mp4"):
        open_input(str(odd))
    with pytest.raises(FrameInputError, match="does not exist"):
        open_input(str(tmp_path / "nothing_here"))
    with pytest.raises(FrameInputError, match="unknown stream scheme 'gopher'"):
        open_input("gopher://127.0.0.1/x")
    with pytest.raises(FrameInputError, match="empty input"):
        open_input("  ")
    with pytest.raises(FrameInputError, match="holds no images"):
        open_input(str(tmp_path / "")).open()  # folder with only notes.xyz


def test_corrupt_and_truncated_videos(tmp_path: Path, carphone: Path, carphone_frames) -> None:
    data = carphone.read_bytes()
    cut = tmp_path / "cut.mp4"            # mp4 keeps its index (moov) at the end: unreadable
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(FrameInputError, match="could not be decoded: corrupt, truncated"):
        VideoFileInput(cut).open()
    junk = tmp_path / "junk.mp4"
    junk.write_bytes(os.urandom(20000))
    with pytest.raises(FrameInputError, match="could not be decoded"):
        open_input(str(junk)).open()
    empty = tmp_path / "empty.avi"
    empty.write_bytes(b"")
    with pytest.raises(FrameInputError, match="is empty"):
        open_input(str(empty)).open()
    # MJPG AVI of the real frames, cut after ~half: plays what is there, says it was cut
    avi = tmp_path / "car.avi"
    w = cv2.VideoWriter(str(avi), cv2.VideoWriter.fourcc(*"MJPG"), 30.0, (176, 144))
    for im in carphone_frames:
        w.write(im)
    w.release()
    full = list(open_input(str(avi)).frames())
    assert len(full) == 120
    raw = avi.read_bytes()
    half = tmp_path / "half.avi"
    half.write_bytes(raw[: len(raw) // 2])
    src = VideoFileInput(half)
    got = list(src.frames())
    assert 20 < len(got) < 100
    assert src.truncated and src.info()["frames"] == 120


def test_image_folder_in_natural_order_and_bad_image(tmp_path: Path, carphone_frames) -> None:
    for i in (0, 1, 2, 10):
        cv2.imwrite(str(tmp_path / f"img{i}.png"), carphone_frames[i * 5])
    (tmp_path / "img3.jpg").write_bytes(b"not a jpeg")
    src = ImageFolderInput(tmp_path, fps=10)
    src.open()
    assert [p.name for p in src.files] == ["img0.png", "img1.png", "img2.png", "img3.jpg", "img10.png"]
    got = [src.read() for _ in range(3)]
    assert [f.pts for f in got] == [0.0, 0.1, 0.2]
    assert np.array_equal(got[1].image, cv2.imread(str(tmp_path / "img1.png")))
    with pytest.raises(FrameInputError, match="img3.jpg could not be decoded"):
        src.read()
    assert src.read().index == 4 and src.read() is None


def test_grabber_keeps_only_the_newest_frame(carphone: Path) -> None:
    states: list[tuple[str, str]] = []
    g = LatestFrameGrabber(lambda: open_input(carphone), realtime=False,
                           on_state=lambda s, m: states.append((s, m)))
    g.start()
    try:
        deadline = time.monotonic() + 20
        while g.state != "ended" and time.monotonic() < deadline:
            time.sleep(0.01)
        seq, frame = g.latest()
    finally:
        g.stop()
    assert g.state == "ended" and states[-1][0] == "ended"
    assert seq == 120 and frame.index == 119
    # nobody took frames while it decoded as fast as it could: all but the last were dropped
    assert g.stats.frames == 120 and g.stats.dropped == 119
    assert [s for s, _ in states][:2] == ["opening", "ok"]


def test_grabber_paces_files_like_a_camera_and_loops(carphone: Path) -> None:
    """At speed 4 (~120 fps) 150 frames take at least 1.25 s (never faster than the
    file's rate); lossless mode hands over every frame, in order, across the loop."""
    g = LatestFrameGrabber(lambda: open_input(carphone), realtime=True, speed=4.0, loop=True, drop=False)
    t0 = time.monotonic()
    g.start()
    seen = []
    try:
        seq = 0
        while len(seen) < 150:
            seq, f = g.wait(seq, 10.0)
            assert f is not None, "no frame within 10 s"
            seen.append((f.index, f.loop))
    finally:
        g.stop()
    elapsed = time.monotonic() - t0
    assert elapsed >= 149 / (29.97 * 4.0) * 0.95
    assert seen[:120] == [(i, 0) for i in range(120)]
    assert seen[120:] == [(i, 1) for i in range(30)]
    assert g.stats.dropped == 0 and g.stats.loops >= 1


def test_a_node_that_is_not_a_camera_is_refused() -> None:
    with pytest.raises(FrameInputError, match="/dev/null could not be opened"):
        CameraInput("/dev/null").open()


def test_missing_camera_waits_and_retries_with_backoff() -> None:
    states = []
    g = LatestFrameGrabber(lambda: open_input("/dev/video-faced-missing"), retry_min_s=0.05,
                           retry_max_s=0.2, on_state=lambda s, m: states.append((s, m)))
    t0 = time.monotonic()
    g.start()
    try:
        assert until(lambda: g.stats.errors >= 4, 30), g.stats
        waited = time.monotonic() - t0
        assert g.running
        assert g.state == "waiting"
        assert "no camera at /dev/video-faced-missing" in g.message
        assert "retrying" in g.message
        # 0.05 + 0.1 + 0.2 s between the four attempts: several attempts, not a busy loop
        # (a lower bound: the backoff's waits, however slow the machine)
        assert waited >= 0.35 - 0.01, waited
        seq, frame = g.wait(0, 0.05)
        assert frame is None
    finally:
        g.stop()
    assert not g.running
    # the state is reported once per change, not per retry
    assert sum(1 for s, _ in states if s == "waiting") == 1


def test_camera_appearing_later_is_picked_up(tmp_path: Path, carphone: Path) -> None:
    """A device that is missing at start is retried until it appears (here a video file
    copied into place stands in for the device node)."""
    target = tmp_path / "late.mp4"
    g = LatestFrameGrabber(lambda: open_input(str(target)), retry_min_s=0.05, retry_max_s=0.1,
                           realtime=True, speed=8.0)
    g.start()
    try:
        assert until(lambda: g.state == "waiting" and g.stats.errors >= 2, 30), (g.state, g.stats)
        target.write_bytes(carphone.read_bytes())
        seq, frame = g.wait(0, 5.0)
        assert frame is not None and frame.image.shape == (144, 176, 3)
    finally:
        g.stop()


def test_vanishing_stream_is_retried(tmp_path: Path) -> None:
    """An HTTP MJPEG stream served on loopback that dies after a few frames: the grabber
    reports waiting and retries instead of failing."""
    import http.server
    import socketserver

    jpg = cv2.imencode(".jpg", np.full((120, 160, 3), 128, np.uint8))[1].tobytes()

    class Handler(http.server.BaseHTTPRequestHandler):
        def do_GET(self) -> None:
            self.send_response(200)
            self.send_header("Content-Type", "multipart/x-mixed-replace; boundary=frame")
            self.end_headers()
            for _ in range(5):
                self.wfile.write(b"--frame\r\nContent-Type: image/jpeg\r\nContent-Length: "
                                 + str(len(jpg)).encode() + b"\r\n\r\n" + jpg + b"\r\n")
                time.sleep(0.02)

        def log_message(self, *a: object) -> None:
            pass

    server = socketserver.ThreadingTCPServer(("127.0.0.1", 0), Handler)
    server.daemon_threads = True
    port = server.server_address[1]
    th = threading.Thread(target=server.serve_forever, daemon=True)
    th.start()
    g = LatestFrameGrabber(lambda: StreamInput(f"http://127.0.0.1:{port}/cam.mjpg", timeout_s=2.0),
                           retry_min_s=0.1, retry_max_s=0.2)
    g.start()
    try:
        seq, frame = g.wait(0, 10.0)
        assert frame is not None and frame.image.shape == (120, 160, 3)
        deadline = time.monotonic() + 10
        while g.stats.reconnects < 1 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert g.stats.reconnects >= 1
        assert g.stats.errors >= 1
    finally:
        g.stop()
        server.shutdown()
        server.server_close()


def test_querycap_decoding_and_listing_does_not_hang(tmp_path: Path) -> None:
    import struct
    raw = struct.pack("<16s32s32sIII12x", b"uvcvideo", b"HD Webcam C615", b"usb-0000:00:14.0-1",
                      (6 << 16) | (1 << 8) | 7, 0x84A00001, 0x04200001)
    info = parse_querycap(raw)
    assert info["driver"] == "uvcvideo" and info["card"] == "HD Webcam C615"
    assert info["version"] == "6.1.7" and info["capture"] is True
    meta = struct.pack("<16s32s32sIII12x", b"uvcvideo", b"HD Webcam C615", b"usb", 0,
                       0x84A00001, 0x04A00000)          # a UVC metadata node
    assert parse_querycap(meta)["capture"] is False
    with pytest.raises(Exception, match="104 bytes"):
        parse_querycap(b"short")
    # non-device files matching the pattern are reported, not fatal
    (tmp_path / "video0").write_text("")
    t0 = time.monotonic()
    cams = list_cameras(str(tmp_path / "video*"))
    assert time.monotonic() - t0 < 5
    assert cams[0]["path"].endswith("video0") and cams[0]["capture"] is False
    assert "error" in cams[0]
    assert camera.first_camera(str(tmp_path / "video*")) is None
    assert isinstance(list_cameras(), list)


@pytest.mark.parametrize("lo, hi, note", [(0.05, 0.2, "retrying every 0.05-0.2 s"), (0.1, 0.1, "retrying every 0.1 s")])
def test_the_retry_note_names_the_delays(lo, hi, note) -> None:
    g = LatestFrameGrabber(lambda: open_input("/dev/video-faced-missing"), retry_min_s=lo, retry_max_s=hi)
    g.start()
    try:
        assert until(lambda: g.stats.errors >= 1, 30), g.stats
        assert g.message.endswith(note), g.message
    finally:
        g.stop()
