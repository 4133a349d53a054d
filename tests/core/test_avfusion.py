"""Audio-visual fusion of the mouth: the pure combiner's rules, and the fusion's
``audiovisual`` layer mode over a webcam-like layer."""

from __future__ import annotations

import pytest

from faced import channels
from faced.core import avfusion as av
from faced.core.frame import Sample
from faced.core.fusion import Fusion, Layer

J = channels.INDEX["jawOpen"]
P = channels.INDEX["mouthPucker"]
MOUTH = channels.mask_for(["mouth", "jaw"])


def vec(**w):
    v, _ = channels.vector(w)
    return v


def test_trusts():
    assert av.camera_trust(1.0) == 1.0
    assert av.camera_trust(1.0, mouth_visible=0.0) == 0.0
    assert av.camera_trust(1.0, yaw_deg=60.0) == 0.0 and 0.5 < av.camera_trust(1.0, yaw_deg=20.0) < 1.0
    assert av.camera_trust(0.4, pitch_deg=10.0) < 0.4
    assert av.audio_trust(1.0, 0.5) == 0.5 and av.audio_trust(2.0) == 1.0


def test_speech_takes_over_when_the_camera_is_unsure():
    cam, aud = vec(jawOpen=0.1), vec(jawOpen=0.6, mouthPucker=0.5)
    out = av.combine(cam, 0.0, aud, 1.0, MOUTH)
    assert out[J] == pytest.approx(0.6) and out[P] == pytest.approx(0.5)
    sure = av.combine(cam, 1.0, aud, 1.0, MOUTH, params=av.AVParams(share=0.3))
    assert sure[J] == pytest.approx(0.1 + 0.3 * 0.5)            # speech still shapes a sure camera


def test_a_clear_camera_mouth_shows_in_silence_and_small_openings_are_damped():
    yawn = av.combine(vec(jawOpen=0.9, mouthSmileLeft=0.7), 1.0, vec(jawOpen=0.0), 0.0, MOUTH)
    assert yawn[J] == pytest.approx(0.9) and yawn[channels.INDEX["mouthSmileLeft"]] == pytest.approx(0.7)
    small = av.combine(vec(jawOpen=0.1), 1.0, vec(), 0.0, MOUTH, params=av.AVParams(small_open=0.2))
    assert small[J] == pytest.approx(0.05)                          # 0.1 * 0.1 / 0.2
    talking = av.combine(vec(jawOpen=0.1), 1.0, vec(jawOpen=0.1), 1.0, MOUTH)
    assert talking[J] == pytest.approx(0.1)                         # no damping while voice is heard
    head = vec(headYaw=30.0)
    assert av.combine(head, 1.0, vec(), 0.0, MOUTH)[channels.INDEX["headYaw"]] == 30.0  # outside the mask


def _fuse(cam_conf, voice, cam_jaw=0.1, lip_jaw=0.6, yaw=0.0):
    f = Fusion([Layer("webcam", priority=20, fade_ms=0.0),
                Layer("lipsync", priority=50, mode="audiovisual", mask=("mouth", "jaw"), fade_ms=0.0)])
    cam = Sample(*channels.vector({"jawOpen": cam_jaw, "headYaw": yaw}), 1.0, cam_conf,
                 {"face": True, "capture_mono": 1.0})
    lip = Sample(*channels.vector({"jawOpen": lip_jaw}), 1.0, 1.0 if voice else 0.0,
                 {"voice": voice, "viseme_confidence": 1.0})
    return f.step(1.0, {"webcam": cam, "lipsync": lip}).values


def test_the_fusion_layer_mode():
    assert _fuse(0.0, True)[J] == pytest.approx(0.6)                # camera lost: speech drives
    sure = _fuse(1.0, True)[J]
    assert 0.1 < sure < 0.6                                         # both
    assert _fuse(1.0, False)[J] == pytest.approx(0.05)              # silence damps a small opening
    assert _fuse(1.0, False, cam_jaw=0.8)[J] == pytest.approx(0.8)  # a silent yawn shows
    assert _fuse(1.0, True, yaw=80.0)[J] == pytest.approx(0.6)      # head turned away: speech
    with pytest.raises(ValueError, match="audiovisual"):
        Layer("x", mode="mix")
