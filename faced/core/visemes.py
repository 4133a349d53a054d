"""Visemes: phones -> visemes (OVRLipSync's 15, Rhubarb's A-H/X, VRM A I U E O) and
visemes -> ARKit weights.

Pure module (numpy only).  Phones are the ARPAbet set of the CMU dictionary, which
PocketSphinx's en-us model recognises (``AA AE AH ... ZH`` plus ``SIL`` and noise
symbols such as ``+NSN+``).  :data:`PHONE_VISEMES` maps each phone to one or two OVR
visemes (a diphthong such as ``OW`` moves from ``oh`` to ``ou``: each part has a share of
the phone's duration); :data:`PHONE_RHUBARB` and :data:`PHONE_VRM` give the other two
sets for the same phones.  :class:`VisemeShapes` turns a mix of OVR visemes into an
ARKit channel vector (the table is faced's own, :data:`OVR_SHAPES`, replaceable per
character); sinks then map ARKit to the character's own shapes through its profile.
"""

from __future__ import annotations

import math

import numpy as np

from faced import channels
from faced.errors import ConfigError

__all__ = [
    "BILABIAL", "OVR_SHAPES", "OVR_VISEMES", "PHONES", "PHONE_RHUBARB", "PHONE_VISEMES", "PHONE_VRM",
    "RHUBARB_SHAPES", "VisemeShapes", "ovr_viseme", "phone_visemes", "share_jaw", "viseme_weights",
]

OVR_VISEMES: tuple[str, ...] = ("sil", "PP", "FF", "TH", "DD", "kk", "CH", "SS", "nn", "RR",
                                "aa", "E", "ih", "oh", "ou")


def _lr(base: str, v: float) -> dict[str, float]:
    return {base + "Left": v, base + "Right": v}


#: Each OVR viseme as ARKit weights (faced's own table; see docs/lipsync.md).
OVR_SHAPES: dict[str, dict[str, float]] = {
    "sil": {},
    "PP": {"mouthClose": 0.0, **_lr("mouthPress", 0.6), "mouthRollLower": 0.3, "mouthRollUpper": 0.2},
    "FF": {"jawOpen": 0.08, "mouthRollLower": 0.6, **_lr("mouthUpperUp", 0.3), "mouthShrugUpper": 0.1},
    "TH": {"jawOpen": 0.15, "tongueOut": 0.4, **_lr("mouthStretch", 0.1)},
    "DD": {"jawOpen": 0.2, **_lr("mouthStretch", 0.2), **_lr("mouthLowerDown", 0.1)},
    "kk": {"jawOpen": 0.25, **_lr("mouthStretch", 0.15), **_lr("mouthLowerDown", 0.1)},
    "CH": {"jawOpen": 0.12, "mouthFunnel": 0.5, "mouthPucker": 0.2, **_lr("mouthUpperUp", 0.2),
           **_lr("mouthLowerDown", 0.2)},
    "SS": {"jawOpen": 0.05, **_lr("mouthStretch", 0.4), **_lr("mouthUpperUp", 0.15),
           **_lr("mouthLowerDown", 0.15)},
    "nn": {"jawOpen": 0.15, "mouthClose": 0.05, **_lr("mouthStretch", 0.1)},
    "RR": {"jawOpen": 0.15, "mouthFunnel": 0.35, "mouthPucker": 0.3},
    "aa": {"jawOpen": 0.7, **_lr("mouthLowerDown", 0.3)},
    "E": {"jawOpen": 0.4, **_lr("mouthStretch", 0.35), **_lr("mouthSmile", 0.1), **_lr("mouthLowerDown", 0.2)},
    "ih": {"jawOpen": 0.25, **_lr("mouthStretch", 0.5), **_lr("mouthSmile", 0.2)},
    "oh": {"jawOpen": 0.5, "mouthFunnel": 0.6, "mouthPucker": 0.2},
    "ou": {"jawOpen": 0.2, "mouthPucker": 0.8, "mouthFunnel": 0.4},
}
assert tuple(OVR_SHAPES) == OVR_VISEMES
_OVR_LOWER = {v.lower(): v for v in OVR_VISEMES}


def ovr_viseme(name: str, path: str = "viseme") -> str:
    """The canonical OVR viseme name for ``name`` (case-insensitive), or ConfigError."""
    hit = _OVR_LOWER.get(str(name).lower()) if isinstance(name, str) else None
    if hit is None:
        raise ConfigError(path, name, "an OVRLipSync viseme: " + " ".join(OVR_VISEMES))
    return hit


def viseme_weights(mix: dict[str, float]) -> dict[str, float]:
    """ARKit weights for a blend of OVR visemes ``{viseme: weight}`` (weights in [0, 1]):
    the weighted sum of their shapes, clamped to [0, 1], mouthClose kept <= jawOpen.
    Every channel any viseme uses is present (0 when unused), so switching visemes
    releases the previous shape."""
    out = dict.fromkeys(_OVR_CHANNELS, 0.0)
    for name, w in mix.items():
        shape = OVR_SHAPES[ovr_viseme(name)]
        wf = float(w)
        if not math.isfinite(wf) or not 0.0 <= wf <= 1.0:
            raise ConfigError(f"viseme {name} weight", w, "a number in 0 .. 1")
        for ch, v in shape.items():
            out[ch] += v * wf
    for ch in out:
        out[ch] = min(1.0, max(0.0, out[ch]))
    out["mouthClose"] = min(out["mouthClose"], out["jawOpen"])
    return out


_OVR_CHANNELS: tuple[str, ...] = tuple(sorted({ch for s in OVR_SHAPES.values() for ch in s},
                                              key=channels.INDEX.__getitem__))


#: The phones of the CMU dictionary (PocketSphinx en-us), stress marks removed, and SIL.
PHONES: tuple[str, ...] = (
    "SIL", "AA", "AE", "AH", "AO", "AW", "AY", "B", "CH", "D", "DH", "EH", "ER", "EY", "F", "G", "HH",
    "IH", "IY", "JH", "K", "L", "M", "N", "NG", "OW", "OY", "P", "R", "S", "SH", "T", "TH", "UH",
    "UW", "V", "W", "Y", "Z", "ZH",
)

#: phone -> ((OVR viseme, share of the phone's duration), ...).  Diphthongs glide.
PHONE_VISEMES: dict[str, tuple[tuple[str, float], ...]] = {
    "SIL": (("sil", 1.0),),
    "AA": (("aa", 1.0),), "AE": (("aa", 1.0),), "AH": (("aa", 1.0),), "AO": (("oh", 1.0),),
    "AW": (("aa", 0.5), ("ou", 0.5)), "AY": (("aa", 0.55), ("ih", 0.45)),
    "EH": (("E", 1.0),), "ER": (("RR", 1.0),), "EY": (("E", 0.5), ("ih", 0.5)),
    "IH": (("ih", 1.0),), "IY": (("ih", 1.0),),
    "OW": (("oh", 0.5), ("ou", 0.5)), "OY": (("oh", 0.5), ("ih", 0.5)),
    "UH": (("ou", 1.0),), "UW": (("ou", 1.0),), "W": (("ou", 1.0),),
    "B": (("PP", 1.0),), "M": (("PP", 1.0),), "P": (("PP", 1.0),),
    "F": (("FF", 1.0),), "V": (("FF", 1.0),),
    "DH": (("TH", 1.0),), "TH": (("TH", 1.0),),
    "D": (("DD", 1.0),), "T": (("DD", 1.0),), "L": (("nn", 1.0),), "N": (("nn", 1.0),),
    "G": (("kk", 1.0),), "K": (("kk", 1.0),), "NG": (("kk", 1.0),), "HH": (("kk", 1.0),),
    "Y": (("ih", 1.0),),
    "CH": (("CH", 1.0),), "JH": (("CH", 1.0),), "SH": (("CH", 1.0),), "ZH": (("CH", 1.0),),
    "S": (("SS", 1.0),), "Z": (("SS", 1.0),),
    "R": (("RR", 1.0),),
}
assert set(PHONE_VISEMES) == set(PHONES)

#: Rhubarb Lip Sync's mouth shapes: A closed (P B M), B slightly open with clenched teeth
#: (most consonants, EE), C open (EH, AE), D wide open (AA), E slightly rounded (AO, ER),
#: F puckered (UW, OW, W), G upper teeth on the lower lip (F, V), H tongue up (L), X idle.
RHUBARB_SHAPES: tuple[str, ...] = ("A", "B", "C", "D", "E", "F", "G", "H", "X")

PHONE_RHUBARB: dict[str, str] = {
    "SIL": "X", "P": "A", "B": "A", "M": "A", "F": "G", "V": "G", "L": "H",
    "AA": "D", "AH": "C", "AE": "C", "EH": "C", "AY": "D", "AW": "D", "EY": "C",
    "AO": "E", "ER": "E", "OY": "E", "R": "E",
    "UW": "F", "UH": "F", "OW": "F", "W": "F",
    "IY": "B", "IH": "B", "Y": "B",
    **{p: "B" for p in ("CH", "D", "DH", "G", "HH", "JH", "K", "N", "NG", "S", "SH", "T", "TH",
                        "Z", "ZH")},
}
assert set(PHONE_RHUBARB) == set(PHONES)

#: phone -> VRM 0.x viseme (A I U E O) or "" for none (consonants keep the neighbours').
PHONE_VRM: dict[str, str] = {
    **{p: "" for p in PHONES},
    "AA": "A", "AE": "A", "AH": "A", "AY": "A", "AW": "A",
    "IY": "I", "IH": "I", "Y": "I",
    "UW": "U", "UH": "U", "W": "U",
    "EH": "E", "EY": "E", "ER": "E",
    "AO": "O", "OW": "O", "OY": "O",
}

#: OVR visemes whose lips must close (or nearly): held through their whole phone.
BILABIAL: frozenset[str] = frozenset({"PP"})


def phone_visemes(phone: str) -> tuple[tuple[str, float], ...]:
    """The OVR viseme parts of a recogniser's phone.  Stress digits are ignored; noise
    and filler symbols (``+NSN+``, ``+SPN+``, ``NSN`` ...) and unknown phones are
    silence."""
    p = phone.strip().upper().rstrip("012")
    return PHONE_VISEMES.get(p, PHONE_VISEMES["SIL"])


class VisemeShapes:
    """OVR viseme mixes -> ARKit channel vectors.

    ``table`` is ``{viseme: {ARKit name: weight}}`` over the 15 OVR visemes (missing
    visemes keep faced's :data:`OVR_SHAPES`).  Consumes a ``(..., 15)`` array of viseme
    weights; emits a ``(..., N_CHANNELS)`` array, clamped to [0, 1], with mouthClose kept
    <= jawOpen.  The ``leave`` channels (the smile) are not driven: the webcam's or the
    rig's smile passes through speech.  :attr:`mask` marks every channel any viseme uses (so a new viseme
    releases the previous one's channels)."""

    def __init__(self, table: dict[str, dict[str, float]] | None = None, path: str = "visemes",
                 leave: tuple[str, ...] = ("mouthSmileLeft", "mouthSmileRight")) -> None:
        shapes = {**OVR_SHAPES}
        for name, mix in (table or {}).items():
            vis = ovr_viseme(name, f"{path}.{name}")
            if not isinstance(mix, dict):
                raise ConfigError(f"{path}.{name}", mix, "a table {ARKit name = weight}")
            shape = {}
            for ch, w in mix.items():
                canon = channels.canonical(ch)
                if canon is None or channels.INDEX[canon] >= channels.N_ARKIT:
                    raise ConfigError(f"{path}.{name}.{ch}", w, "an ARKit blendshape name")
                if isinstance(w, bool) or not isinstance(w, (int, float)) or not 0.0 <= w <= 1.0:
                    raise ConfigError(f"{path}.{name}.{ch}", w, "a number in 0 .. 1")
                shape[canon] = float(w)
            shapes[vis] = shape
        self.matrix = np.zeros((len(OVR_VISEMES), channels.N_CHANNELS))
        for i, vis in enumerate(OVR_VISEMES):
            for ch, w in shapes[vis].items():
                self.matrix[i, channels.INDEX[ch]] = w
        for ch in leave:                  # channels speech leaves to the layers below (a smile)
            self.matrix[:, channels.INDEX[ch]] = 0.0
        self.mask: np.ndarray = np.asarray(self.matrix.any(axis=0), dtype=bool)
        self.mask[channels.INDEX["jawOpen"]] = True
        self.mask[channels.INDEX["mouthClose"]] = True
        self._close = channels.INDEX["mouthClose"]
        self._jaw = channels.INDEX["jawOpen"]
        #: the jawOpen of the closed lips (PP), what :func:`share_jaw` closes the jaw to
        self.closed_jaw = float(self.matrix[OVR_VISEMES.index("PP"), self._jaw])

    def vectors(self, mix: np.ndarray) -> np.ndarray:
        """ARKit vectors for viseme weights ``mix`` (shape ``(..., 15)``)."""
        out = np.minimum(np.maximum(np.asarray(mix, dtype=float) @ self.matrix, 0.0), 1.0)   # (np.clip is slow)
        out[..., self._close] = np.minimum(out[..., self._close], out[..., self._jaw])
        return out

    def weights(self, mix: np.ndarray) -> dict[str, float]:
        """``{ARKit name: value}`` over :attr:`mask` for one mix (shape ``(15,)``)."""
        v = self.vectors(mix)
        return {channels.CHANNEL_NAMES[i]: float(v[i]) for i in np.flatnonzero(self.mask)}


def share_jaw(vectors: np.ndarray, energy_jaw: np.ndarray | float, mix: np.ndarray,
              closed_jaw: float = 0.0) -> np.ndarray:
    """``method = "both"``: jawOpen comes from the energy layer (which follows loudness
    at once and, adapted to the voice, ranks open vowels best), except while the lips
    close (the PP share ``c`` of ``mix``), where the jaw closes with them:
    ``(1 - c) x energy + c x closed_jaw`` (PP's own jawOpen, 0 in faced's table).  The
    rest of the mix does not hold the jaw open through a closure: the rounding that
    carries through one ("m" of "moon") shapes the lips, not the jaw (until session 11
    its visemes' jaw was kept there, and a rounded vowel's 0.2-0.5 opened the lips of
    the p/b/m next to it).  ``vectors`` ``(..., N_CHANNELS)``, ``mix`` ``(..., 15)``;
    returns a new array."""
    out = np.array(vectors, dtype=float, copy=True)
    j = channels.INDEX["jawOpen"]
    closure = np.clip(np.asarray(mix)[..., OVR_VISEMES.index("PP")], 0.0, 1.0)
    out[..., j] = (1.0 - closure) * np.asarray(energy_jaw, dtype=float) + closure * closed_jaw
    return out
