"""Audio-visual fusion of the mouth: the webcam's mouth and lip-sync's, per channel, by
their confidences.

Pure module (numpy only).  :func:`camera_trust` turns what the webcam knows (tracker
confidence, mouth visibility, head pose) into a trust in [0, 1]; :func:`audio_trust`
does the same for lip-sync (voice activity, viseme posterior).  :func:`combine` consumes
both channel vectors and trusts and emits the fused vector over the mouth and jaw
channels.  The rules (docs/lipsync.md):

1. **Speech when the camera is unsure** - the weight of the audio is ``a (1 - c)`` plus
   ``a c share`` (``share`` = how much a sure camera still lets speech shape the mouth):
   with the mouth occluded or the head turned away (c -> 0) speech drives the mouth.
2. **A clear camera mouth shows** - without voice (a = 0) the camera's values pass
   unchanged above ``small_open``: a silent yawn or a smile stays.
3. **Silence damps small false openings** - when the voice detector is confident of
   silence (activity -> 0), camera openings below ``small_open`` shrink smoothly
   (``v * (v / small_open)``), on the opening channels only (jaw and lips apart).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from faced import channels
from faced.core.frame import Sample
from faced.schema import opt

__all__ = ["AVParams", "OPENING", "audio_trust", "camera_trust", "combine", "fuse_layer"]

_IDX = channels.INDEX
#: Channels that open the mouth (damped in silence when small).
OPENING: tuple[str, ...] = ("jawOpen", "mouthLowerDownLeft", "mouthLowerDownRight", "mouthUpperUpLeft",
                            "mouthUpperUpRight", "mouthFunnel", "mouthStretchLeft", "mouthStretchRight")
_OPEN = np.zeros(channels.N_CHANNELS, dtype=bool)
_OPEN[[_IDX[n] for n in OPENING]] = True
_YAW, _PITCH = _IDX["headYaw"], _IDX["headPitch"]


@dataclass(frozen=True)
class AVParams:
    """The combiner's rules (module docstring)."""

    share: float = opt(0.3, "how much speech shapes the mouth when the camera is sure", min=0.0, max=1.0)
    small_open: float = opt(0.2, "camera openings below this are damped in silence", min=0.0, max=1.0)
    yaw_limit_deg: float = opt(50.0, "head yaw at which the camera no longer sees the mouth",
                               min=1.0, max=180.0)
    pitch_limit_deg: float = opt(40.0, "head pitch at which the camera no longer sees the mouth",
                                 min=1.0, max=180.0)


def camera_trust(tracker_confidence: float, mouth_visible: float = 1.0, yaw_deg: float = 0.0,
                 pitch_deg: float = 0.0, params: AVParams | None = None) -> float:
    """Trust in the camera's mouth: confidence x visibility x a pose factor that falls
    from 1 (frontal) to 0 at ``yaw_limit_deg`` / ``pitch_limit_deg``."""
    p = params or AVParams()
    pose = max(0.0, 1.0 - (abs(yaw_deg) / p.yaw_limit_deg) ** 2) * \
        max(0.0, 1.0 - (abs(pitch_deg) / p.pitch_limit_deg) ** 2)
    c = float(tracker_confidence) * float(mouth_visible) * pose
    return min(1.0, max(0.0, c))


def audio_trust(voice_activity: float, viseme_posterior: float = 1.0) -> float:
    """Trust in lip-sync's mouth: voice activity x the viseme's posterior."""
    return min(1.0, max(0.0, float(voice_activity) * float(viseme_posterior)))


def combine(camera: np.ndarray, c: float, audio: np.ndarray, a: float, mask: np.ndarray,
            voice_activity: float | None = None, params: AVParams | None = None) -> np.ndarray:
    """The fused vector: ``camera`` with the channels in ``mask`` replaced by the rules.
    ``voice_activity`` (default ``a``) drives the silence damping."""
    p = params or AVParams()
    out = np.array(camera, dtype=float, copy=True)
    c = min(1.0, max(0.0, c))
    a = min(1.0, max(0.0, a))
    va = a if voice_activity is None else min(1.0, max(0.0, voice_activity))
    cam = out[mask]
    damp = _OPEN[mask] & (cam < p.small_open)
    if p.small_open > 0 and va < 1.0:
        shrunk = cam * (cam / p.small_open)
        cam = np.where(damp, cam + (1.0 - va) * (shrunk - cam), cam)
    wa = a * ((1.0 - c) + c * p.share)
    out[mask] = cam + wa * (np.asarray(audio, dtype=float)[mask] - cam)
    return out


def fuse_layer(out: np.ndarray, sample: Sample, mask: np.ndarray, alpha: float,
               below: dict[str, Sample | None], params: AVParams | None = None) -> np.ndarray:
    """The fusion's ``audiovisual`` layer mode: ``out`` (the layers below, the webcam's
    mouth and head among them) fused with the lip-sync ``sample`` over ``mask``.  The
    camera's trust comes from the sample below that carries ``capture_mono`` and a
    ``face`` flag (the webcam's), its confidence, ``mouth_visible`` if given and the
    head pose in ``out``; the audio's from ``alpha`` (the layer's strength: voice
    activity faded) and the sample's ``viseme_confidence`` if given."""
    cam = next((s for s in below.values() if s is not None and s is not sample and "face" in s.extra),
               None)
    if cam is None:
        c = 0.0
    else:
        c = camera_trust(cam.confidence if cam.extra.get("face", True) else 0.0,
                         float(cam.extra.get("mouth_visible", 1.0)), float(out[_YAW]), float(out[_PITCH]),
                         params)
    post = float(sample.extra.get("viseme_confidence", 1.0) or 1.0)
    a = audio_trust(alpha, post)
    return combine(out, c, sample.values, a, mask, voice_activity=alpha, params=params)
