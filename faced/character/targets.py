"""The 52 ARKit morph targets of the generated head, as displacement fields.

:func:`face_targets` consumes the merged face vertex array and its attributes (face
angles, lip side, jaw weight, part ranges) and emits ``{ARKit name: (n, 3) delta}``
for every name in :data:`faced.channels.ARKIT_NAMES`.  Skin, lip flaps and brows share
one field per target (so brows stay on the skin); lids are re-posed exactly; jaw
targets rotate or slide everything that follows the jaw.  Pure numpy.
"""

from __future__ import annotations

import numpy as np

from faced.channels import ARKIT_NAMES
from faced.character import parts as pt
from faced.character import skin as sk
from faced.character.skin import gauss, smoothstep

JAW_OPEN_DEG = 21.0
JAW_PIVOT = np.array([0.0, -0.022, -0.012])


def _rot_x(points: np.ndarray, deg: float, pivot: np.ndarray) -> np.ndarray:
    a = np.radians(deg)
    rel = points - pivot
    y = rel[:, 1] * np.cos(a) - rel[:, 2] * np.sin(a)
    z = rel[:, 1] * np.sin(a) + rel[:, 2] * np.cos(a)
    return np.stack([rel[:, 0], y, z], 1) + pivot - points


def face_targets(pos: np.ndarray, attrs: dict[str, np.ndarray],
                 ranges: dict[str, slice]) -> dict[str, np.ndarray]:
    n = len(pos)
    th = np.nan_to_num(attrs["theta"])
    ph = np.nan_to_num(attrs["phi"], nan=-999.0)
    side = np.nan_to_num(attrs["side"])
    jaw = np.nan_to_num(attrs["jaw"])
    has_angles = ~np.isnan(attrs["theta"]) & np.isnan(attrs["lid"])   # skin, flaps, brows
    mask = has_angles.astype(float)
    v = ph - sk.PHI_MOUTH
    up = ((v > 0.01) | (side > 0)).astype(float)
    lo = ((v < -0.01) | (side < 0)).astype(float)
    corner_v = (np.abs(v) <= 0.01) & (side == 0)
    up[corner_v] = lo[corner_v] = 0.5

    mouth_span = smoothstep(sk.THETA_CORNER + 6, sk.THETA_CORNER - 2, np.abs(th))
    band_up = up * np.exp(-(np.clip(v, 0, None) / 6.0) ** 2) * mouth_span * mask
    band_lo = lo * np.exp(-(np.clip(-v, 0, None) / 6.5) ** 2) * mouth_span * mask
    mouth_area = gauss(th, ph, 0, sk.PHI_MOUTH, 27, 11) * mask
    left = smoothstep(-4, 4, th)               # the character's left half (+X)
    sides = {"Left": (1.0, left), "Right": (-1.0, 1.0 - left)}
    X, Y, Z = np.eye(3)

    def vec(w: np.ndarray, d) -> np.ndarray:
        return w[:, None] * np.asarray(d, dtype=float)[None, :]

    t: dict[str, np.ndarray] = {}
    zero = np.zeros((n, 3))

    # ---- jaw
    follows = jaw[:, None]
    t["jawOpen"] = _rot_x(pos, JAW_OPEN_DEG, JAW_PIVOT) * follows
    t["jawForward"] = vec(jaw, (0, -0.001, 0.0075))
    t["jawLeft"] = vec(jaw, (0.0075, 0, 0))
    t["jawRight"] = vec(jaw, (-0.0075, 0, 0))
    close_lo = lo * np.exp(-(np.clip(-v, 0, None) / 5.0) ** 2) * mouth_span * mask
    close_up = up * np.exp(-(np.clip(v, 0, None) / 4.0) ** 2) * mouth_span * mask
    t["mouthClose"] = -t["jawOpen"] * 0.8 * close_lo[:, None] + vec(close_up, (0, -0.0045, 0.001))

    # ---- lips, whole mouth
    taper = np.sqrt(np.clip(1 - (th / (sk.THETA_CORNER + 2)) ** 2, 0, 1))
    corner_w = gauss(np.abs(th), v, sk.THETA_CORNER, 0, 7, 7) * mask
    sgn = np.sign(th)
    t["mouthFunnel"] = (vec(band_up * taper, (0, 0.0045, 0.006)) + vec(band_lo * taper, (0, -0.0055, 0.006))
                        + vec(corner_w * sgn, (-0.006, 0, 0)) + vec(corner_w, (0, 0, 0.002)))
    pucker = gauss(th, v, 0, 0, 24, 9) * mask
    t["mouthPucker"] = vec(pucker, (0, 0, 0.009)) + np.stack(
        [-0.42 * pos[:, 0] * pucker, zero[:, 1], zero[:, 2]], 1)
    t["mouthLeft"] = vec(mouth_area, (0.0085, 0, -0.001))
    t["mouthRight"] = vec(mouth_area, (-0.0085, 0, -0.001))
    t["mouthRollLower"] = vec(band_lo * np.exp(-(v / 4.0) ** 2) * taper, (0, 0.0022, -0.0055))
    t["mouthRollUpper"] = vec(band_up * np.exp(-(v / 4.0) ** 2) * taper, (0, -0.0022, -0.0055))
    chin = lo * gauss(th, v, 0, -9, 16, 10) * mask
    t["mouthShrugLower"] = vec(band_lo * taper, (0, 0.0035, 0.0015)) + vec(chin, (0, 0.003, 0.002))
    t["mouthShrugUpper"] = vec(band_up * taper, (0, 0.003, 0.001))

    for word, (s, half) in sides.items():
        cw = gauss(th, v, s * sk.THETA_CORNER, 0, 9, 9) * mask
        cheek = gauss(th, ph, s * 30, -13, 9, 8) * mask
        t[f"mouthSmile{word}"] = vec(cw, (s * 0.0035, 0.0072, -0.003)) + vec(cheek, (0, 0.0035, 0.0015))
        t[f"mouthFrown{word}"] = vec(cw, (s * 0.001, -0.0065, -0.001))
        narrow = gauss(th, v, s * sk.THETA_CORNER, 0, 5, 5) * mask
        t[f"mouthDimple{word}"] = vec(narrow, (s * 0.003, 0, -0.0055))
        wide = gauss(th, v, s * (sk.THETA_CORNER + 2), 0, 12, 7) * mask
        t[f"mouthStretch{word}"] = vec(wide, (s * 0.0075, -0.003, -0.002))
        thin = np.exp(-((np.abs(v) - 3.0) / 2.2) ** 2) * (1 - np.exp(-(v / 1.2) ** 2))
        press = half * mouth_span * mask
        t[f"mouthPress{word}"] = (vec(press * up * thin, (0, -0.003, -0.0012))
                                  + vec(press * lo * thin, (0, 0.003, -0.0012))
                                  + vec(press * np.exp(-(v / 2.5) ** 2), (0, 0, -0.0024)))
        t[f"mouthLowerDown{word}"] = vec(band_lo * half, (0, -0.0065, 0.001))
        t[f"mouthUpperUp{word}"] = vec(band_up * half, (0, 0.0058, 0.001))

        # ---- brows, cheeks, nose
        t[f"browDown{word}"] = vec(gauss(th, ph, s * 19, 17, 13, 7) * mask, (-s * 0.0025, -0.0055, 0.0008)) \
            + vec(gauss(th, ph, s * 6, 14, 5, 6) * mask, (-s * 0.001, -0.002, 0))
        t[f"browOuterUp{word}"] = vec(gauss(th, ph, s * 33, 18, 9, 8) * mask, (0, 0.0065, 0))
        sq = gauss(th, ph, s * 29, -6, 10, 6) * mask
        t[f"cheekSquint{word}"] = vec(sq, (0, 0.0065, 0.0025))
        t[f"noseSneer{word}"] = vec(gauss(th, ph, s * 7, -12, 5, 6) * mask, (s * 0.001, 0.0055, 0.0012)) \
            + vec(gauss(th, ph, s * 5, -4, 4, 4) * mask, (0, 0.0012, -0.0004)) \
            + vec(band_up * gauss(th, v, s * 8, 0, 8, 30) * mask, (0, 0.0018, 0))

    t["browInnerUp"] = vec((gauss(th, ph, 11, 18, 8, 7) + gauss(th, ph, -11, 18, 8, 7)) * mask,
                           (0, 0.0065, 0))
    puff = (gauss(th, ph, 33, -24, 12, 10) + gauss(th, ph, -33, -24, 12, 10)) * mask
    normal_dir = np.stack([np.sin(np.radians(th)), zero[:, 0], np.cos(np.radians(th))], 1)
    t["cheekPuff"] = normal_dir * (0.011 * puff)[:, None] + vec(band_up + band_lo, (0, 0, 0.0015))

    # ---- tongue
    tongue = ranges["tongue"]
    out = np.zeros((n, 3))
    front = attrs["front"][tongue]
    out[tongue] = np.stack([np.zeros_like(front), -0.003 * front - 0.001,
                            0.012 + 0.02 * front], 1)
    out[tongue, 0] = -(pos[tongue, 0]) * 0.2 * front
    t["tongueOut"] = out + vec(band_lo, (0, -0.0045, 0.0008)) + vec(band_up, (0, 0.001, 0.0005))

    # ---- eyes: lids re-posed; the skin below follows squint
    lid_poses = {
        "eyeBlink": pt.LidPose(upper=-25.0, lower=-21.0),
        "eyeSquint": pt.LidPose(upper=15.0, lower=-11.0),
        "eyeWide": pt.LidPose(upper=42.0, lower=-33.0),
        "eyeLookUp": pt.LidPose(upper=40.0, lower=-17.0),
        "eyeLookDown": pt.LidPose(upper=5.0, lower=-31.0),
    }
    for word, (s, _) in sides.items():
        lid_range = ranges[f"lids{'L' if s > 0 else 'R'}"]
        centre = pt.eye_centre(s)
        base = pt.lid_positions(centre, pt.OPEN)
        names = dict(lid_poses)
        # looking "in" turns toward the nose: -X for the left eye, +X for the right
        names["eyeLookIn"] = pt.LidPose(shift=-s * 12.0)
        names["eyeLookOut"] = pt.LidPose(shift=s * 12.0)
        for stem, pose in names.items():
            d = np.zeros((n, 3))
            d[lid_range] = pt.lid_positions(centre, pose) - base
            t[f"{stem}{word}"] = d
        t[f"eyeSquint{word}"] = t[f"eyeSquint{word}"] + vec(
            gauss(th, ph, s * sk.THETA_EYE, sk.PHI_EYE - 11, 8, 4) * mask, (0, 0.0022, 0.0006))
        t[f"eyeBlink{word}"] = t[f"eyeBlink{word}"] + vec(
            gauss(th, ph, s * sk.THETA_EYE, sk.PHI_EYE + 11, 9, 4) * mask, (0, -0.0012, 0))

    # the mouth cavity follows the lips it sits behind: each of its vertices takes the
    # displacement of the nearest skin vertex, fading with depth (the jaw targets keep the
    # cavity's own jaw weight)
    bag = ranges["mouth"]
    skin = np.arange(ranges["skin"].start, ranges["skin"].stop)
    near_mouth = skin[(np.abs(th[skin]) < 45) & (np.abs(v[skin]) < 25)]
    d2 = ((pos[bag][:, None, :] - pos[near_mouth][None, :, :]) ** 2).sum(-1)
    nearest = near_mouth[np.argmin(d2, axis=1)]
    fade = np.exp(-(np.sqrt(d2.min(axis=1)) / 0.012) ** 2)[:, None]
    for name in ARKIT_NAMES:
        if not name.startswith("jaw"):
            t[name][bag] = t[name][nearest] * fade

    missing = [name for name in ARKIT_NAMES if name not in t]
    if missing:
        raise AssertionError(f"targets not defined: {missing}")
    return {name: np.asarray(t[name], dtype=np.float64) for name in ARKIT_NAMES}


__all__ = ["JAW_OPEN_DEG", "JAW_PIVOT", "face_targets"]
