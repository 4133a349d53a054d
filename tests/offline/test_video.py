"""Grey decoding of ``faced.offline.video``: an MJPG file's luma decoded alone (against
Pillow's decode of the same JPEGs to their luma), other codecs converted from BGR as the
tracker would (identical landmarks), damaged packets counted, bad options refused."""

from __future__ import annotations

import io
from pathlib import Path

import cv2
import numpy as np
import pytest

from faced.devices.trackers.dlib import DlibTracker
from faced.errors import ConfigError
from faced.offline.video import LandmarkSource, LumaVideoInput


@pytest.fixture(scope="module")
def mjpg(carphone_frames, tmp_path_factory) -> Path:
    """The first 40 carphone frames at 320x240 as an MJPG .avi (what webcams record)."""
    path = tmp_path_factory.mktemp("mjpg") / "carphone.avi"
    w = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*"MJPG"), 30.0, (320, 240))
    for im in carphone_frames[:40]:
        w.write(cv2.resize(im, (320, 240), interpolation=cv2.INTER_CUBIC))
    w.release()
    return path


def pillow_luma(path: Path) -> np.ndarray:
    """Each frame's JPEG cut out of the AVI's ``00dc`` chunks (fourcc, little-endian size,
    data) and decoded by Pillow to its luma alone (draft mode "L"), as (n, h, w)."""
    from PIL import Image

    data, out, i = path.read_bytes(), [], 0
    while (i := data.find(b"00dc", i)) >= 0:
        size = int.from_bytes(data[i + 4:i + 8], "little")
        jpeg = data[i + 8:i + 8 + size]
        i += 8 + size
        if jpeg[:2] == b"\xff\xd8":
            im = Image.open(io.BytesIO(jpeg))
            im.draft("L", im.size)
            out.append(np.asarray(im.convert("L")))
    return np.stack(out)


def test_an_mjpg_file_is_decoded_to_its_luma(mjpg: Path) -> None:
    src = LumaVideoInput(mjpg)
    frames = list(src.frames())
    assert src.luma and len(frames) == 40 and not src.damaged
    grey = np.stack([f.image for f in frames])
    assert grey.shape == (40, 240, 320) and grey.dtype == np.uint8
    # the JPEG's Y plane as Pillow's own libjpeg decodes it
    ref = pillow_luma(mjpg).astype(int)
    assert ref.shape == grey.shape
    d = np.abs(grey - ref)
    assert d.mean() < 0.05 and d.max() <= 1          # the same integer IDCT: identical here
    # OpenCV's colour decode converted to grey is another image (chroma rounding)
    bgr = [f.image for f in LandmarkSource(mjpg, "dlib", decode="bgr")._input.frames()]
    conv = np.stack([cv2.cvtColor(im, cv2.COLOR_BGR2GRAY) for im in bgr]).astype(int)
    assert np.abs(conv - ref).mean() > 2 * d.mean()
    # the same media times as the colour path
    assert [f.pts for f in frames] == [f.pts for f in LandmarkSource(mjpg, "dlib", decode="bgr")._input.frames()]


def test_other_codecs_give_the_trackers_own_grey_and_the_same_landmarks(carphone: Path, carphone_frames) -> None:
    src = LumaVideoInput(carphone)
    grey = [f.image for f in src.frames()]
    assert not src.luma and len(grey) == len(carphone_frames)
    for g, im in zip(grey, carphone_frames, strict=True):
        np.testing.assert_array_equal(g, cv2.cvtColor(im, cv2.COLOR_BGR2GRAY))
    a = [lm for _i, _t, lm, _im in LandmarkSource(carphone, "dlib")][:30]
    with DlibTracker() as tr:
        b = [tr.track(im, i / 30) for i, im in enumerate(carphone_frames[:30])]
    for x, y in zip(a, b, strict=True):
        assert (x is None) == (y is None)
        if x is not None and y is not None:
            np.testing.assert_array_equal(x.points, y.points)
            assert x.confidence == y.confidence


def test_a_damaged_packet_is_a_blank_frame_counted(mjpg: Path, tmp_path: Path) -> None:
    data = bytearray(mjpg.read_bytes())
    starts = [i for i in range(len(data) - 2) if data[i:i + 3] == b"\xff\xd8\xff"]
    assert len(starts) == 40
    data[starts[10]:starts[10] + 2] = b"\0\0"          # frame 10 loses its start-of-image marker
    bad = tmp_path / "damaged.avi"
    bad.write_bytes(bytes(data))
    source = LandmarkSource(bad, "dlib")
    out = list(source)
    assert len(out) == 40 and source._input.damaged == [10]
    assert not out[10][3].any() and out[10][2] is None          # blank, no face
    assert out[9][2] is not None and out[12][2] is not None      # found again after it
    assert any("1 frames were not decodable JPEG packets" in e and "frame 10" in e for e in source.errors)


def test_decode_options_are_checked(mjpg: Path) -> None:
    with pytest.raises(ConfigError, match="decode"):
        LandmarkSource(mjpg, "dlib", decode="yuv")
    with pytest.raises(ConfigError, match="the mediapipe tracker needs colour frames"):
        LandmarkSource(mjpg, "mediapipe", decode="luma")
    assert LandmarkSource(mjpg, "mediapipe")._input.__class__.__name__ == "VideoFileInput"
