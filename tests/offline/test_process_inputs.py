"""`faced process` on whole real files as a new user meets them: a complete MP4 whose
header counts more samples than its edit list shows is not called truncated; a file cut
in the middle is, with the counts."""

from __future__ import annotations

import functools
from pathlib import Path

import cv2
from support.cli import faced_cli


faced = functools.partial(faced_cli, timeout=240)


def test_a_complete_video_is_not_called_truncated(tmp_path) -> None:
    """py-feat's no_face.mp4 is whole: 98 samples in its header, 95 frames after its edit
    list (FFmpeg shows those).  It was reported as "ended before the frame count its header
    announces (truncated)"."""
    from tests.support.data import feat_clip
    clip = feat_clip("no_face.mp4")
    cap = cv2.VideoCapture(str(clip))
    header = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
    shown = 0
    while cap.read()[0]:
        shown += 1
    cap.release()
    assert (header, shown) == (98, 95)
    out = tmp_path / "o.jsonl"
    proc = faced("process", str(clip), "--out", str(out), "--no-progress")
    assert proc.returncode == 0, proc.stderr
    assert len(out.read_text().splitlines()) == 95
    assert "truncated" not in proc.stderr and "warning" not in proc.stderr, proc.stderr


def test_a_cut_video_is_said_with_its_counts(tmp_path: Path, carphone: Path) -> None:
    """An MJPG AVI of carphone's 120 frames cut in half plays what it has and says so."""
    cap = cv2.VideoCapture(str(carphone))
    avi = tmp_path / "car.avi"
    w = cv2.VideoWriter(str(avi), cv2.VideoWriter.fourcc(*"MJPG"), 30.0, (176, 144))
    while True:
        ok, im = cap.read()
        if not ok:
            break
        w.write(im)
    w.release()
    cap.release()
    half = tmp_path / "half.avi"
    raw = avi.read_bytes()
    half.write_bytes(raw[: len(raw) // 2])
    out = tmp_path / "o.jsonl"
    proc = faced("process", str(half), "--out", str(out), "--no-progress")
    assert proc.returncode == 0, proc.stderr
    n = len(out.read_text().splitlines())
    assert 20 < n < 100
    assert f"warning: {half}: ended after {n} of the 120 frames its header announces (truncated?)" \
        in proc.stderr, proc.stderr


def test_a_bad_input_is_one_line(tmp_path) -> None:
    """What a user sees for a file that is not a video is our one line: OpenCV's and its
    FFmpeg's own lines ("moov atom not found", "[ WARN:0@...] global cap.cpp ...") came
    before it."""
    fake = tmp_path / "notes.mp4"
    fake.write_text("not a video\n")
    for bad in (fake, tmp_path / "missing.mp4"):
        proc = faced("process", str(bad), "--out", str(tmp_path / "o.jsonl"), "--no-progress")
        assert proc.returncode == 2
        assert proc.stderr.splitlines() == [proc.stderr.strip()] and proc.stderr.startswith(
            f"faced process: error: video file {bad} "), proc.stderr


def test_a_photo_of_several_small_faces(tmp_path) -> None:
    """py-feat's multi_face.jpg (1000 x 667, a group): dlib's detector finds no face at the
    first detection width (320) and 3 at 640; a video tries the next width on the next frame,
    a photo has no next frame: it read "1 frames, 0 with a face".  Now each image tries every
    width."""
    from tests.support.data import feat_clip
    out = tmp_path / "o.jsonl"
    proc = faced("process", str(feat_clip("multi_face.jpg")), "--out", str(out), "--no-progress")
    assert proc.returncode == 0, proc.stderr
    assert "1 frames, 1 with a face" in proc.stderr and "several faces" in proc.stderr, proc.stderr
    assert len(out.read_text().splitlines()) == 1
