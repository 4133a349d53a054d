"""Canonical channels: ARKit's 52 blendshapes, head rotation and eye gaze.

A frame inside faced is a float vector of ``N_CHANNELS`` values laid out as:

* ``0..51``  the 52 ARKit blendshape weights (camelCase names, values in [0, 1]);
* ``52..54`` ``headYaw``, ``headPitch``, ``headRoll`` in degrees;
* ``55..58`` ``eyeYawLeft``, ``eyePitchLeft``, ``eyeYawRight``, ``eyePitchRight`` in degrees.

Angles follow the character's own frame (glTF: +Y up, +Z out of the face, +X to the
character's left): yaw > 0 turns the face to the character's left, pitch > 0 looks up,
roll > 0 tilts the top of the head toward the character's right shoulder (a positive
rotation about +Z).  "Left" and "Right" in
channel names are the subject's (the character's) own sides, as in ARKit.

Regions group channels so configs can mask whole areas: brows, eyes, cheeks, nose, mouth,
jaw, tongue, head, gaze.  Pure module: standard library and numpy only.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable

import numpy as np

from faced.errors import ConfigError

ARKIT_NAMES: tuple[str, ...] = (
    "eyeBlinkLeft", "eyeLookDownLeft", "eyeLookInLeft", "eyeLookOutLeft", "eyeLookUpLeft",
    "eyeSquintLeft", "eyeWideLeft",
    "eyeBlinkRight", "eyeLookDownRight", "eyeLookInRight", "eyeLookOutRight", "eyeLookUpRight",
    "eyeSquintRight", "eyeWideRight",
    "jawForward", "jawLeft", "jawRight", "jawOpen",
    "mouthClose", "mouthFunnel", "mouthPucker", "mouthLeft", "mouthRight",
    "mouthSmileLeft", "mouthSmileRight", "mouthFrownLeft", "mouthFrownRight",
    "mouthDimpleLeft", "mouthDimpleRight", "mouthStretchLeft", "mouthStretchRight",
    "mouthRollLower", "mouthRollUpper", "mouthShrugLower", "mouthShrugUpper",
    "mouthPressLeft", "mouthPressRight", "mouthLowerDownLeft", "mouthLowerDownRight",
    "mouthUpperUpLeft", "mouthUpperUpRight",
    "browDownLeft", "browDownRight", "browInnerUp", "browOuterUpLeft", "browOuterUpRight",
    "cheekPuff", "cheekSquintLeft", "cheekSquintRight",
    "noseSneerLeft", "noseSneerRight",
    "tongueOut",
)
assert len(ARKIT_NAMES) == 52

HEAD_NAMES: tuple[str, ...] = ("headYaw", "headPitch", "headRoll")
GAZE_NAMES: tuple[str, ...] = ("eyeYawLeft", "eyePitchLeft", "eyeYawRight", "eyePitchRight")

CHANNEL_NAMES: tuple[str, ...] = ARKIT_NAMES + HEAD_NAMES + GAZE_NAMES
N_ARKIT = len(ARKIT_NAMES)
N_CHANNELS = len(CHANNEL_NAMES)

INDEX: dict[str, int] = {name: i for i, name in enumerate(CHANNEL_NAMES)}
HEAD_SLICE = slice(N_ARKIT, N_ARKIT + 3)
GAZE_SLICE = slice(N_ARKIT + 3, N_CHANNELS)

#: Per-channel bounds used when values are clamped: weights [0, 1], angles in degrees.
LOWER = np.array([0.0] * N_ARKIT + [-180.0] * 3 + [-90.0] * 4)
UPPER = np.array([1.0] * N_ARKIT + [180.0] * 3 + [90.0] * 4)
IS_WEIGHT = np.array([True] * N_ARKIT + [False] * (N_CHANNELS - N_ARKIT))


def _region(*prefixes: str, names: Iterable[str] = ()) -> tuple[str, ...]:
    out = [n for n in CHANNEL_NAMES if any(n.startswith(p) for p in prefixes)]
    out += [n for n in names if n not in out]
    return tuple(out)


REGIONS: dict[str, tuple[str, ...]] = {
    "brows": _region("brow"),
    "eyes": tuple(n for n in ARKIT_NAMES if n.startswith(("eyeBlink", "eyeSquint", "eyeWide"))),
    "gaze": tuple(n for n in ARKIT_NAMES if n.startswith("eyeLook")) + GAZE_NAMES,
    "cheeks": _region("cheek"),
    "nose": _region("nose"),
    "mouth": _region("mouth"),
    "jaw": _region("jaw"),
    "tongue": _region("tongue"),
    "head": HEAD_NAMES,
}
REGION_NAMES: tuple[str, ...] = tuple(REGIONS)
assert sorted(sum(REGIONS.values(), ())) == sorted(CHANNEL_NAMES)

#: For each channel, the index of its region in REGION_NAMES.
REGION_OF = np.zeros(N_CHANNELS, dtype=np.intp)
for _r, (_name, _members) in enumerate(REGIONS.items()):
    for _m in _members:
        REGION_OF[INDEX[_m]] = _r

_LOWER_INDEX = {name.lower(): name for name in CHANNEL_NAMES}
_SIDE_SUFFIX = re.compile(r"^(?P<stem>.+?)[_.\- ]?(?P<side>l|r|left|right)$", re.IGNORECASE)


def canonical(name: str) -> str | None:
    """Return the canonical channel name for ``name``, or None if it is not a channel.

    Accepts the canonical camelCase spelling in any case and the ``_L``/``_R`` (also
    ``.L``, ``Left``/``Right``) side suffixes: ``eyeBlink_L`` -> ``eyeBlinkLeft``.
    """
    hit = _LOWER_INDEX.get(name.lower())
    if hit is not None:
        return hit
    m = _SIDE_SUFFIX.match(name)
    if m:
        side = "Left" if m.group("side").lower().startswith("l") else "Right"
        return _LOWER_INDEX.get((m.group("stem") + side).lower())
    return None


def mask_for(spec: Iterable[str], path: str = "mask") -> np.ndarray:
    """A boolean channel mask from region and channel names.

    ``"all"`` selects every channel; a name prefixed with ``!`` removes a region or
    channel from what was selected so far (``["all", "!head"]``).  An empty spec selects
    nothing.  Unknown names raise :class:`ConfigError` listing what is allowed.
    """
    mask = np.zeros(N_CHANNELS, dtype=bool)
    for i, raw in enumerate(spec):
        item = raw[1:] if raw.startswith("!") else raw
        value = not raw.startswith("!")
        if item == "all":
            mask[:] = value
        elif item in REGIONS:
            mask[[INDEX[n] for n in REGIONS[item]]] = value
        else:
            name = canonical(item)
            if name is None:
                raise ConfigError(
                    f"{path}[{i}]", raw,
                    "'all', a region (" + ", ".join(REGION_NAMES) + "), "
                    "a channel name (ARKit camelCase, head*, eye*), optionally prefixed by '!'",
                )
            mask[INDEX[name]] = value
    return mask


def vector(weights: dict[str, float] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Values and mask vectors from a ``{channel name: value}`` map (names canonicalised).

    Unknown names raise :class:`ConfigError`.
    """
    values = np.zeros(N_CHANNELS)
    mask = np.zeros(N_CHANNELS, dtype=bool)
    for name, value in (weights or {}).items():
        canon = canonical(name)
        if canon is None:
            raise ConfigError(name, value, "a channel name (ARKit camelCase or _L/_R spelling)")
        values[INDEX[canon]] = float(value)
        mask[INDEX[canon]] = True
    return values, mask


def euler_to_quat(yaw: float, pitch: float, roll: float) -> tuple[float, float, float, float]:
    """Quaternion (x, y, z, w) in the glTF frame for yaw/pitch/roll in degrees.

    Rotation order: yaw about +Y, then pitch about the yawed -X (pitch > 0 looks up), then
    roll about the resulting +Z; i.e. q = q_yaw * q_pitch * q_roll.
    """
    hy, hp, hr = math.radians(yaw) / 2.0, math.radians(-pitch) / 2.0, math.radians(roll) / 2.0
    cy, sy = math.cos(hy), math.sin(hy)
    cp, sp = math.cos(hp), math.sin(hp)
    cr, sr = math.cos(hr), math.sin(hr)
    # q_yaw = (0, sy, 0, cy); q_pitch = (sp, 0, 0, cp); q_roll = (0, 0, sr, cr)
    # q_yaw * q_pitch
    x1, y1, z1, w1 = cy * sp, sy * cp, -sy * sp, cy * cp
    # (q_yaw * q_pitch) * q_roll
    x = x1 * cr + y1 * sr
    y = y1 * cr - x1 * sr
    z = z1 * cr + w1 * sr
    w = w1 * cr - z1 * sr
    return (x, y, z, w)


def quat_to_euler(q: tuple[float, float, float, float] | np.ndarray) -> tuple[float, float, float]:
    """(yaw, pitch, roll) in degrees from a glTF-frame quaternion (x, y, z, w); inverse of
    :func:`euler_to_quat` (for |pitch| < 90)."""
    x, y, z, w = (float(v) for v in q)
    n = math.sqrt(x * x + y * y + z * z + w * w) or 1.0
    x, y, z, w = x / n, y / n, z / n, w / n
    r02 = 2 * (x * z + w * y)
    r22 = 1 - 2 * (x * x + y * y)
    r12 = 2 * (y * z - w * x)
    r10 = 2 * (x * y + w * z)
    r11 = 1 - 2 * (x * x + z * z)
    b = math.asin(max(-1.0, min(1.0, -r12)))
    yaw = math.degrees(math.atan2(r02, r22))
    roll = math.degrees(math.atan2(r10, r11))
    return (yaw, -math.degrees(b), roll)


def gltf_to_unity_quat(q: tuple[float, float, float, float]) -> tuple[float, float, float, float]:
    """glTF (right-handed) rotation to Unity's left-handed frame (X mirrored): (x, -y, -z, w)."""
    x, y, z, w = q
    return (x, -y, -z, w)


def unity_to_gltf_quat(q: tuple[float, float, float, float]) -> tuple[float, float, float, float]:
    x, y, z, w = q
    return (x, -y, -z, w)


__all__ = ["ARKIT_NAMES",
           "HEAD_NAMES",
           "GAZE_NAMES",
           "CHANNEL_NAMES",
           "N_ARKIT",
           "N_CHANNELS",
           "INDEX",
           "HEAD_SLICE",
           "GAZE_SLICE",
           "LOWER",
           "UPPER",
           "IS_WEIGHT",
           "REGIONS",
           "REGION_NAMES",
           "REGION_OF",
           "canonical",
           "mask_for",
           "vector",
           "euler_to_quat",
           "quat_to_euler",
           "gltf_to_unity_quat",
           "unity_to_gltf_quat"]
