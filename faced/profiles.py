"""Character profiles: canonical ARKit channels -> a character's own blendshape names.

A profile is a list of output names and a sparse non-negative matrix ``M`` (outputs x 52)
so that ``out = clip(M @ arkit_weights, 0, 1)``: one channel may drive several shapes and
one shape may mix several channels (as the paper combines Brows Up and Eyes Wide).

Built in: ``arkit`` (identity, the default), ``vrm`` (VRM 0.x presets), ``vrm1`` (VRM 1.0
expression presets), ``fuse`` (Adobe Fuse / Mixamo "Face Plus" names of the paper's
characters).  Named profiles are TOML files found by :mod:`faced.resources` (package data
``faced/data/characters``: ``arkit-pascal``, ``example``; user folders first)::

    name = "mychar"
    prefix = ""                 # prepended to every output name (e.g. "Facial_Blends.")
    [shapes]
    Jaw_Open = { jawOpen = 1.0 }
    Smile = { mouthSmileLeft = 0.5, mouthSmileRight = 0.5 }

Pure module (reads a file only in ``load``).
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from faced import channels, resources
from faced.core.linear import LinearMap
from faced.errors import ConfigError

__all__ = ["Profile", "from_table", "load", "load_file", "search_dirs", "BUILTIN", "ARKIT", "VRM", "VRM1", "FUSE"]

_A = channels.ARKIT_NAMES


@dataclass(frozen=True)
class Profile:
    name: str
    map: LinearMap  # outputs x the 52 ARKit weights, clipped to [0, 1]
    identity: bool = False

    @property
    def outputs(self) -> tuple[str, ...]:
        return self.map.outputs

    @property
    def matrix(self) -> np.ndarray:
        """(len(outputs), 52) coefficients."""
        return self.map.matrix

    def apply(self, arkit: np.ndarray) -> np.ndarray:
        """Character weights from the 52 ARKit weights."""
        if self.identity:
            return arkit
        return self.map.apply(arkit)

    def as_dict(self) -> dict[str, dict[str, float]]:
        """``{output name: {ARKit name: coefficient}}``."""
        return self.map.as_table()


def from_table(name: str, shapes: dict[str, dict[str, float]], prefix: str = "",
               source: str | None = None) -> Profile:
    table: dict[str, dict[str, float]] = {}
    for out_name, mix in shapes.items():
        row = table.setdefault(prefix + out_name, {})
        if not isinstance(mix, dict):
            raise ConfigError(f"shapes.{out_name}", mix, "a table {ARKit name = coefficient}", source)
        for ch, coef in mix.items():
            canon = channels.canonical(ch)
            if canon is None or channels.INDEX[canon] >= channels.N_ARKIT:
                raise ConfigError(f"shapes.{out_name}.{ch}", coef, "an ARKit blendshape name", source)
            if not isinstance(coef, (int, float)) or isinstance(coef, bool) or not 0 <= coef <= 4:
                raise ConfigError(f"shapes.{out_name}.{ch}", coef, "a number in 0 .. 4", source)
            row[canon] = float(coef)
    return Profile(name, LinearMap.from_table(table, _A))


def _lr(base: str, coef: float = 1.0, left: str = "Left", right: str = "Right") -> dict[str, float]:
    return {base + left: coef, base + right: coef}


ARKIT = Profile("arkit", LinearMap(_A, _A, np.eye(channels.N_ARKIT)), identity=True)

VRM = from_table("vrm", {
    "A": {"jawOpen": 1.0},
    "I": _lr("mouthStretch", 0.5),
    "U": {"mouthPucker": 1.0},
    "E": _lr("mouthLowerDown", 0.5),
    "O": {"mouthFunnel": 1.0},
    "Blink_L": {"eyeBlinkLeft": 1.0},
    "Blink_R": {"eyeBlinkRight": 1.0},
    "Joy": _lr("mouthSmile", 0.5),
    "Angry": _lr("browDown", 0.5),
    "Sorrow": {**_lr("mouthFrown", 0.35), "browInnerUp": 0.3},
    "Fun": _lr("cheekSquint", 0.5),
    "LookUp": _lr("eyeLookUp", 0.5),
    "LookDown": _lr("eyeLookDown", 0.5),
    "LookLeft": {"eyeLookOutLeft": 0.5, "eyeLookInRight": 0.5},
    "LookRight": {"eyeLookInLeft": 0.5, "eyeLookOutRight": 0.5},
})


def _fuse_shapes() -> dict[str, dict[str, float]]:
    t: dict[str, dict[str, float]] = {}
    for side in ("Left", "Right"):
        t[f"Blink_{side}"] = {f"eyeBlink{side}": 1.0}
        t[f"BrowsDown_{side}"] = {f"browDown{side}": 1.0}
        t[f"BrowsIn_{side}"] = {f"browDown{side}": 0.5}
        t[f"BrowsOuterLower_{side}"] = {f"browDown{side}": 0.3}
        t[f"BrowsUp_{side}"] = {f"browOuterUp{side}": 0.7, "browInnerUp": 0.3}
        t[f"CheekPuff_{side}"] = {"cheekPuff": 1.0}
        t[f"EyesWide_{side}"] = {f"eyeWide{side}": 1.0}
        t[f"Frown_{side}"] = {f"mouthFrown{side}": 1.0}
        t[f"JawRotateY_{side}"] = {f"jaw{side}": 0.3}
        t[f"JawRotateZ_{side}"] = {f"jaw{side}": 0.2}
        t[f"LowerLipDown_{side}"] = {f"mouthLowerDown{side}": 1.0}
        t[f"Midmouth_{side}"] = {f"mouth{side}": 1.0}
        t[f"MouthNarrow_{side}"] = {"mouthPucker": 1.0}
        t[f"MouthWhistle_NarrowAdjust_{side}"] = {"mouthFunnel": 1.0}
        t[f"NoseScrunch_{side}"] = {f"noseSneer{side}": 1.0}
        t[f"Smile_{side}"] = {f"mouthSmile{side}": 1.0}
        t[f"Squint_{side}"] = {f"eyeSquint{side}": 1.0}
        t[f"UpperLipUp_{side}"] = {f"mouthUpperUp{side}": 1.0}
    t.update({
        "JawBackward": {"mouthClose": 0.2},
        "JawForeward": {"jawForward": 1.0},
        "Jaw_Down": {"jawOpen": 1.0},
        "Jaw_Left": {"jawLeft": 1.0},
        "Jaw_Right": {"jawRight": 1.0},
        "Jaw_Up": {"mouthClose": 1.0},
        "LowerLipIn": {"mouthRollLower": 1.0},
        "LowerLipOut": {"mouthShrugLower": 1.0},
        "MouthDown": _lr("mouthFrown", 0.5),
        "MouthOpen": {"jawOpen": 0.5},
        "MouthUp": {"mouthShrugUpper": 1.0},
        "TongueUp": {"tongueOut": 1.0},
        "UpperLipIn": {"mouthRollUpper": 1.0},
        "UpperLipOut": {"mouthShrugUpper": 0.5},
    })
    return t


FUSE = from_table("fuse", _fuse_shapes())

#: VRM 1.0 expression presets (VRMC_vrm expressions.preset), from the same mixes as VRM 0.x.
_VRM1_NAMES = {"A": "aa", "I": "ih", "U": "ou", "E": "ee", "O": "oh", "Blink_L": "blinkLeft",
               "Blink_R": "blinkRight", "Joy": "happy", "Angry": "angry", "Sorrow": "sad", "Fun": "relaxed",
               "LookUp": "lookUp", "LookDown": "lookDown", "LookLeft": "lookLeft", "LookRight": "lookRight"}
VRM1 = from_table("vrm1", {**{_VRM1_NAMES[k]: v for k, v in VRM.as_dict().items()},
                           "surprised": {**_lr("eyeWide", 0.5), "browInnerUp": 0.5}})
BUILTIN = {"arkit": ARKIT, "vrm": VRM, "vrm1": VRM1, "fuse": FUSE}


def search_dirs() -> list[Path]:
    """Where user profiles named without a path are looked up, in order."""
    return resources.search_dirs("characters")


def load(spec: str, path: str = "profile") -> Profile:
    """A profile by built-in name, by name in the search dirs, or by TOML file path."""
    if spec in BUILTIN:
        return BUILTIN[spec]
    return load_file(resources.resolve("characters", spec, path, builtin=BUILTIN))


def load_file(file: Path) -> Profile:
    try:
        data = tomllib.loads(Path(file).read_text())
    except (OSError, tomllib.TOMLDecodeError) as err:
        raise ConfigError("profile", str(file), f"a readable TOML file ({err})") from err
    unknown = set(data) - {"name", "prefix", "shapes"}
    if unknown:
        k = sorted(unknown)[0]
        raise ConfigError(k, data[k], "known keys: name, prefix, shapes", str(file))
    shapes = data.get("shapes")
    if not isinstance(shapes, dict) or not shapes:
        raise ConfigError("shapes", shapes, "a non-empty table of output shapes", str(file))
    return from_table(str(data.get("name", Path(file).stem)), shapes, str(data.get("prefix", "")), str(file))
