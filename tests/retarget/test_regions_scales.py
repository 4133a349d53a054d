"""The mouth held by the fit spread at other face sizes and sharpness (real video rescaled
with OpenCV): a clean face is not held, wolfgang's hand is (docs/fidelity.md, "Session 12:
holds on clean faces")."""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np

from faced.devices import trackers
from faced.devices.camera import open_input
from faced.retarget.options import NeutralOptions, RetargetOptions
from faced.retarget.pipeline import Retargeter
from tests.support.data import feat_clip


def _track(frames, size: tuple[int, int], interpolation: int) -> list:
    tracker = trackers.create("dlib")
    try:
        return [tracker.track(cv2.resize(im, size, interpolation=interpolation), i / 30)
                for i, im in enumerate(frames)]
    finally:
        tracker.close()


def _held(track: list) -> tuple[np.ndarray, np.ndarray]:
    """Per frame: the mouth held (by any rule), and held by the fit spread alone (held with
    it and not without it, on the same tracks)."""
    held = []
    for limit in (None, 0.0):
        o = RetargetOptions(neutral=NeutralOptions(load_at_start=False, save_on_capture=False))
        if limit is not None:
            o = dataclasses.replace(o, robust=dataclasses.replace(o.robust, fit_spread_limit=limit))
        rt = Retargeter(o)
        held.append(np.array(["mouth" in rt.update(lm, i / 30).implausible for i, lm in enumerate(track)]))
    return held[0], held[0] & ~held[1]


def test_a_blurred_upscaled_clean_face_is_not_held(carphone_frames) -> None:
    """bench.process's clean face (carphone upscaled bicubic to 640x480) upscaled 3x more,
    bilinear (1920x1440: a cheap webcam's blur at a large face): the old rule (the 0.8 px
    floor subtracted, a median of the last 5 samples at 0.010) held the mouth on 60 of its
    120 frames; measured 0 now."""
    base = [cv2.resize(f, (640, 480), interpolation=cv2.INTER_CUBIC) for f in carphone_frames]
    track = _track(base, (1920, 1440), cv2.INTER_LINEAR)
    assert all(lm is not None for lm in track)
    _, held = _held(track)
    assert held.mean() < 0.01, np.flatnonzero(held)


def test_a_small_face_under_a_hand_is_held() -> None:
    """wolfgang at half size (320x180, bicubic: eye distance ~70 px): her hand over the
    mouth (frames 100-228): the old rule's cue held the mouth on 70 % of those frames (the
    0.8 px floor took most of a small face's spread away); with the shape checks the mouth
    is held on at least 95 % of them now (the cue alone: 95.3 %), and never in frames 0-55
    (no hand)."""
    frames = []
    for i, f in enumerate(open_input(feat_clip("WolfgangLanger_Pexels.mp4")).frames()):
        if i >= 229:
            break
        frames.append(f.image)
    track = _track(frames, (320, 180), cv2.INTER_CUBIC)
    held, _ = _held(track)
    assert held[100:229].mean() >= 0.9, held[100:229].mean()
    assert not held[:56].any()
