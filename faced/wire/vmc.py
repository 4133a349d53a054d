"""Fused frames -> VMC Performer bundles: blendshape names, bone rest poses, eye easing.

Pure code (standard library and numpy): :class:`VmcMapper` consumes a
:class:`~faced.core.frame.FusedFrame` and emits the bytes of one VMC bundle (layout in
:class:`faced.wire.osc.VmcEncoder`).  It holds the only state the mapping needs: the
time origin of ``/VMC/Ext/T`` and the eye angles it eases back to rest while gaze is
unknown; time comes from the frames (``frame.mono``), never from a clock.

``/VMC/Ext/Bone/Pos`` carries each bone's *local position* and rotation in Unity's
left-handed frame (the VMC reference sender sends ``Transform.localPosition``; EVMC4U
applies it while ``BonePositionSynchronize`` is on, its default).  A position of
(0, 0, 0) would put the bone at its parent's origin, so every bone goes out with its rest
position: the receiver's own avatar's (read by :mod:`faced.character.avatar`) or the
template humanoid below.

The template humanoid (:data:`TEMPLATE_HUMANOID`) is the armature that the VRM Add-on
for Blender (saturday06/VRM-Addon-for-Blender, ``editor/make_armature.py``, operator
"Add VRM Humanoid") makes with its default proportions: height 1.70 m, 8 heads, eyes a
fifth of two thirds of a head off the centre line, half a head below the top.  Its rest
pose has identity rotations (a normalised VRM T-pose); positions are in metres, in
Unity's frame (+Y up, the character faces +Z, its left is -X).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from faced import channels
from faced.core.frame import FusedFrame
from faced.wire.frames import frame_floats
from faced.wire.osc import VmcEncoder

__all__ = ["BoneRest", "RestPose", "TEMPLATE_HUMANOID", "DEFAULT_REST", "FACE_BONES", "BODY_BONES",
           "VmcMapper", "quat_mul"]

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]
IDENTITY: Quat = (0.0, 0.0, 0.0, 1.0)

FACE_BONES = ("Head", "LeftEye", "RightEye")

#: (Unity HumanBodyBones name, local position in Unity metres) of the template humanoid,
#: parents before children.  Hips is relative to the avatar's root.
TEMPLATE_HUMANOID: tuple[tuple[str, Vec3], ...] = (
    ("Hips", (0.0, 0.85, 0.0)),
    ("Spine", (0.0, 0.1594, 0.0)),
    ("Chest", (0.0, 0.1198, 0.0)),
    ("Neck", (0.0, 0.2875, 0.0)),
    ("Head", (0.0, 0.1417, 0.0)),
    ("LeftEye", (-0.0283, 0.0354, 0.0)),
    ("RightEye", (0.0283, 0.0354, 0.0)),
    ("LeftUpperLeg", (-0.0531, 0.0797, 0.0)),
    ("RightUpperLeg", (0.0531, 0.0797, 0.0)),
    ("LeftLowerLeg", (0.0, -0.4223, 0.0)),
    ("RightLowerLeg", (0.0, -0.4223, 0.0)),
    ("LeftFoot", (0.0, -0.4223, 0.0)),
    ("RightFoot", (0.0, -0.4223, 0.0)),
    ("LeftToes", (0.0, -0.085, 0.1733)),
    ("RightToes", (0.0, -0.085, 0.1733)),
    ("LeftShoulder", (-0.025, 0.2875, 0.0)),
    ("RightShoulder", (0.025, 0.2875, 0.0)),
    ("LeftUpperArm", (-0.08, 0.0, 0.0)),
    ("RightUpperArm", (0.08, 0.0, 0.0)),
    ("LeftLowerArm", (-0.3187, 0.0, 0.0)),
    ("RightLowerArm", (0.3187, 0.0, 0.0)),
    ("LeftHand", (-0.255, 0.0, 0.0)),
    ("RightHand", (0.255, 0.0, 0.0)),
    ("LeftThumbProximal", (0.0, 0.0, 0.0299)),
    ("RightThumbProximal", (0.0, 0.0, 0.0299)),
    ("LeftThumbIntermediate", (-0.0244, 0.0, 0.0244)),
    ("RightThumbIntermediate", (0.0244, 0.0, 0.0244)),
    ("LeftThumbDistal", (-0.0183, 0.0, 0.0183)),
    ("RightThumbDistal", (0.0183, 0.0, 0.0183)),
    ("LeftIndexProximal", (-0.0797, 0.0, 0.0299)),
    ("RightIndexProximal", (0.0797, 0.0, 0.0299)),
    ("LeftIndexIntermediate", (-0.0295, 0.0, 0.0)),
    ("RightIndexIntermediate", (0.0295, 0.0, 0.0)),
    ("LeftIndexDistal", (-0.0221, 0.0, 0.0)),
    ("RightIndexDistal", (0.0221, 0.0, 0.0)),
    ("LeftMiddleProximal", (-0.0797, 0.0, 0.01)),
    ("RightMiddleProximal", (0.0797, 0.0, 0.01)),
    ("LeftMiddleIntermediate", (-0.0345, 0.0, 0.0)),
    ("RightMiddleIntermediate", (0.0345, 0.0, 0.0)),
    ("LeftMiddleDistal", (-0.0258, 0.0, 0.0)),
    ("RightMiddleDistal", (0.0258, 0.0, 0.0)),
    ("LeftRingProximal", (-0.0797, 0.0, -0.01)),
    ("RightRingProximal", (0.0797, 0.0, -0.01)),
    ("LeftRingIntermediate", (-0.0295, 0.0, 0.0)),
    ("RightRingIntermediate", (0.0295, 0.0, 0.0)),
    ("LeftRingDistal", (-0.0221, 0.0, 0.0)),
    ("RightRingDistal", (0.0221, 0.0, 0.0)),
    ("LeftLittleProximal", (-0.0797, 0.0, -0.0299)),
    ("RightLittleProximal", (0.0797, 0.0, -0.0299)),
    ("LeftLittleIntermediate", (-0.0223, 0.0, 0.0)),
    ("RightLittleIntermediate", (0.0223, 0.0, 0.0)),
    ("LeftLittleDistal", (-0.0167, 0.0, 0.0)),
    ("RightLittleDistal", (0.0167, 0.0, 0.0)),
)
#: Every template bone that is not a face bone, in the order sent.
BODY_BONES: tuple[str, ...] = tuple(n for n, _ in TEMPLATE_HUMANOID if n not in FACE_BONES)


@dataclass(frozen=True, slots=True)
class BoneRest:
    """A bone's rest pose in Unity's frame: local position (m) and local rotation."""

    position: Vec3
    rotation: Quat = IDENTITY


@dataclass(frozen=True)
class RestPose:
    """Rest poses by Unity HumanBodyBones name; ``source`` says where they came from."""

    bones: dict[str, BoneRest]
    source: str = "template humanoid (VRM Add-on for Blender defaults)"

    @classmethod
    def template(cls) -> RestPose:
        return cls({name: BoneRest(pos) for name, pos in TEMPLATE_HUMANOID})

    def merged_over(self, base: RestPose) -> RestPose:
        """These bones, with ``base``'s for the bones this pose lacks."""
        return RestPose({**base.bones, **self.bones}, self.source)


DEFAULT_REST = RestPose.template()


def quat_mul(a: Quat, b: Quat) -> Quat:
    """Hamilton product a * b of (x, y, z, w) quaternions."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz)


_NA = channels.N_ARKIT
_G = channels.GAZE_SLICE.start


class VmcMapper:
    """One VMC bundle per fused frame.

    ``names`` are the Blend/Val names in order and ``weights`` maps the 52 ARKit weights
    to one value per name (a character profile's ``apply``).  Bones sent: ``Head``, then
    ``LeftEye``/``RightEye`` in every bundle when ``eyes`` (gaze angles while gaze is
    known; otherwise the last angles easing to rest with time constant ``ease_s``), then
    with ``body`` every other bone of ``rest`` at its rest pose (a still body, so a
    receiver that marks every joint it gets as tracked keeps its proportions).
    ``t0``: the time origin of ``/VMC/Ext/T`` (default: the first frame's ``mono``).
    """

    def __init__(self, names: Sequence[str], weights: Callable[[np.ndarray], np.ndarray],
                 rest: RestPose = DEFAULT_REST, eyes: bool = True, body: bool = False,
                 ease_s: float = 0.15, t0: float | None = None) -> None:
        base = rest.merged_over(DEFAULT_REST)
        self.rest = base
        self._weights = weights
        self.eyes = eyes
        self.ease_s = float(ease_s)
        self.t0 = t0
        bones = ["Head"] + (["LeftEye", "RightEye"] if eyes else [])
        if body:
            bones += [n for n in base.bones if n not in FACE_BONES]
        self.bones = tuple(bones)
        self._encoder = VmcEncoder(names, bones=self.bones)
        self.size = self._encoder.size
        n = len(names)
        # every float of the bundle in the encoder's slot order: t, the values, 7 per bone
        slots = np.zeros(self._encoder.n_floats)
        fl = slots[1 + n:].reshape(len(self.bones), 7)
        for i, name in enumerate(self.bones):
            r = base.bones[name]
            fl[i, :3] = r.position
            fl[i, 3:] = r.rotation
        self._n = n
        k = 3 if eyes else 1
        self._rest_rot = [base.bones[b].rotation for b in self.bones[:k]]
        self._eye_angles = [0.0, 0.0, 0.0, 0.0]   # yaw/pitch left, yaw/pitch right (degrees)
        self._eye_rots: tuple[list[float], list[float]] | None = None  # (angles, their rotations)
        self._last_mono: float | None = None
        # the bundle being written: the encoder's template with every slot above in it;
        # a frame writes only what moves (the time, the values, the head's rotation, the
        # eyes' when they change) and the bundle is its bytes (big-endian float32 words)
        self._buf = self._encoder.with_slots(slots)
        words = self._encoder.words.tolist()
        self._t_word = words[0]
        self._w_words = self._encoder.words[1:1 + n]
        self._head_words = words[1 + n + 3:1 + n + 7]
        self._eye_words = np.asarray(words[1 + n + 10:1 + n + 14] + words[1 + n + 17:1 + n + 21], dtype=np.intp)
        self._eyes_written: list[float] | None = None   # the eye rotations now in the buffer

    @property
    def eye_angles(self) -> tuple[float, float, float, float]:
        """The eye angles (yaw, pitch left; yaw, pitch right) of the last bundle."""
        a = self._eye_angles
        return (a[0], a[1], a[2], a[3])

    def _update_eyes(self, frame: FusedFrame, gaze: list[float]) -> None:
        if frame.gaze_known:
            self._eye_angles = gaze
        elif self._last_mono is not None and any(self._eye_angles):   # (at rest: nothing to ease)
            dt = max(0.0, frame.mono - self._last_mono)
            k = math.exp(-dt / self.ease_s) if self.ease_s > 0 else 0.0
            self._eye_angles = [a * k for a in self._eye_angles]

    def _eye_rotations(self) -> list[float]:
        """Both eyes' rotations in Unity's frame, flat, each rest rotation composed before
        the animation (made again only when the angles change)."""
        a = self._eye_angles
        cached = self._eye_rots
        if cached is None or cached[0] != a:      # at rest the eyes do not change
            to_unity, rest, quat = channels.gltf_to_unity_quat, self._rest_rot, channels.euler_to_quat
            cached = self._eye_rots = (a, [*quat_mul(rest[1], to_unity(quat(a[0], a[1], 0.0))),
                                           *quat_mul(rest[2], to_unity(quat(a[2], a[3], 0.0)))])
        return cached[1]

    def encode(self, frame: FusedFrame) -> bytes:
        """The bundle of ``frame``, written in place into the prepared bundle: byte for
        byte what the generic OSC encoder spells (tests/wire/test_vmc_mapper.py)."""
        if self.t0 is None:
            self.t0 = frame.mono
        vals, head = frame_floats(frame)   # shared with the msgpack encoder of this frame
        buf = self._buf
        buf[self._t_word] = frame.mono - self.t0
        buf[self._w_words] = self._weights(frame.values[:_NA])
        hx, hy, hz, hw = quat_mul(self._rest_rot[0], channels.gltf_to_unity_quat(head))
        w = self._head_words
        buf[w[0]] = hx
        buf[w[1]] = hy
        buf[w[2]] = hz
        buf[w[3]] = hw
        if self.eyes:
            self._update_eyes(frame, vals[_G:_G + 4])
            rots = self._eye_rotations()
            if rots is not self._eyes_written:    # at rest the eyes do not change
                buf[self._eye_words] = rots
                self._eyes_written = rots
        self._last_mono = frame.mono
        return buf.tobytes()
