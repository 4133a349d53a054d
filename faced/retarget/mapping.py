"""AU weights -> ARKit blendshape weights: a sparse linear map with a bias, clamped.

Consumes an AU vector (order :data:`faced.retarget.action_units.AU_KEYS`); emits the
weights of the ARKit channels the mapping names:

    w[out] = clip(bias[out] + sum_k M[out, k] * au[k], 0, 1)

A mapping is a TOML file (``faced/data/mappings/<name>.toml``, one per character)::

    name = "default"
    description = "..."
    [weights]
    jawOpen = { AU27 = 1.0 }
    browInnerUp = { AU2L = 0.5, AU2R = 0.5, AU1 = 0.5 }
    mouthLeft = { AU14L = 1.0, AU14R = -1.0 }      # negative terms are allowed
    [bias]                                          # optional
    eyeSquintLeft = 0.1

Channel names are canonicalised (``eyeBlink_L`` is accepted).  :func:`load_mapping`
finds a name in ``$XDG_CONFIG_HOME/faced/mappings`` then the repository's
``faced/data/mappings``; ``default`` is also built in (:data:`DEFAULT_TABLE`).  The compiled
form keeps the non-zero entries as index arrays (a COO sparse matrix) and applies
them with one ``np.bincount``.  Pure module.
"""

from __future__ import annotations

import math
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from faced import channels, resources
from faced.core.linear import LinearMap
from faced.errors import ConfigError
from faced.retarget.action_units import AU_INDEX, AU_KEYS

__all__ = ["DEFAULT_TABLE", "LEGACY_CHANNELS", "LEGACY_ROWS", "DEFAULT_DESCRIPTION", "Mapping", "CompiledMapping",
           "default_mapping", "search_dirs", "read_mapping", "load_mapping"]

#: The built-in default: each AU drives the ARKit shape of the same movement; sided AUs
#: drive the same side (the subject's).  Mirrors faced/data/mappings/default.toml.
DEFAULT_TABLE: dict[str, dict[str, float]] = {
    "jawOpen": {"JAW": 1.0},
    "mouthSmileLeft": {"AU12L": 1.0},
    "mouthSmileRight": {"AU12R": 1.0},
    "mouthLeft": {"MSL": 1.0},
    "mouthRight": {"MSR": 1.0},
    "browOuterUpLeft": {"AU2L": 1.0},
    "browOuterUpRight": {"AU2R": 1.0},
    "browInnerUp": {"AU2L": 0.5, "AU2R": 0.5, "AU1": 0.5},
    "browDownLeft": {"AU4L": 1.0},
    "browDownRight": {"AU4R": 1.0},
    "eyeBlinkLeft": {"AU43L": 1.0},
    "eyeBlinkRight": {"AU43R": 1.0},
    "eyeWideLeft": {"AU5L": 1.0},
    "eyeWideRight": {"AU5R": 1.0},
    "mouthFrownLeft": {"AU15L": 1.0},
    "mouthFrownRight": {"AU15R": 1.0},
    "mouthPucker": {"AU18": 1.0},
    "mouthFunnel": {"AU22": 1.0},
    "mouthStretchLeft": {"AU20": 1.0},
    "mouthStretchRight": {"AU20": 1.0},
    "mouthClose": {"AU26": 1.0, "AU27": -1.0},
    "jawLeft": {"AU30L": 1.0},
    "jawRight": {"AU30R": 1.0},
    "cheekSquintLeft": {"AU12L": 0.3},
    "cheekSquintRight": {"AU12R": 0.3},
    # beyond the paper's set (issue 9): more of the 52 from 68 points
    # the lower lid rising, and the cheek raiser (AU6) a smile brings: 68 points do not see the
    # cheek, the lip corner's rise stands in for it (docs/retarget.md)
    "eyeSquintLeft": {"AU7L": 1.0, "AU12L": 0.4, "AU43L": 0.4},
    "eyeSquintRight": {"AU7R": 1.0, "AU12R": 0.4, "AU43R": 0.4},
    "noseSneerLeft": {"AU9L": 1.0},
    "noseSneerRight": {"AU9R": 1.0},
    "mouthUpperUpLeft": {"AU10L": 1.0},
    "mouthUpperUpRight": {"AU10R": 1.0},
    "mouthLowerDownLeft": {"AU16L": 1.0},
    "mouthLowerDownRight": {"AU16R": 1.0},
    "mouthPressLeft": {"AU24L": 1.0},
    "mouthPressRight": {"AU24R": 1.0},
    "mouthRollUpper": {"AU28T": 1.0},
    "mouthRollLower": {"AU28B": 1.0},
    "mouthShrugLower": {"AU17": 1.0},
    "mouthShrugUpper": {"AU17": 0.5},
    "mouthDimpleLeft": {"AU14DL": 1.0},
    "mouthDimpleRight": {"AU14DR": 1.0},
}
#: The 25 channels the mapping drove before issue 9 (benchmarks compare against them).
LEGACY_CHANNELS: tuple[str, ...] = tuple(list(DEFAULT_TABLE)[:25])
#: Rows of the mapping before issue 9 that changed since: mouth sideways from the paper's
#: AU14 states (which mix smile and sideways motion; a symmetric smile cancels).
LEGACY_ROWS: dict[str, dict[str, float]] = {
    "jawOpen": {"AU27": 1.0},
    "mouthLeft": {"AU14L": 1.0, "AU14R": -1.0},
    "mouthRight": {"AU14R": 1.0, "AU14L": -1.0},
}
DEFAULT_DESCRIPTION = ("faced's hand-made default: each action unit drives the ARKit shape of "
                       "the same movement on the subject's same side")


@dataclass(frozen=True)
class Mapping:
    """A named AU -> ARKit table: ``table[arkit][au] = coefficient``, ``bias[arkit]``."""

    name: str
    table: dict[str, dict[str, float]]
    bias: dict[str, float] = field(default_factory=dict)
    description: str = ""

    def __post_init__(self) -> None:
        # canonical channel names and checked AU keys, however the mapping was built
        table: dict[str, dict[str, float]] = {}
        for out, terms in self.table.items():
            row = table.setdefault(_arkit(out, f"weights.{out}", self.name or "mapping"), {})
            for au, coef in terms.items():
                if au not in AU_INDEX:
                    raise ConfigError(f"weights.{out}.{au}", coef, "an AU key: " + ", ".join(AU_KEYS),
                                      self.name or "mapping")
                row[au] = row.get(au, 0.0) + float(coef)
        bias = {_arkit(k, f"bias.{k}", self.name or "mapping"): float(v) for k, v in self.bias.items()}
        object.__setattr__(self, "table", table)
        object.__setattr__(self, "bias", bias)

    @classmethod
    def from_data(cls, data: dict, source: str = "mapping") -> Mapping:
        """Validate parsed TOML; raises ConfigError naming the key, value and what is allowed."""
        known = {"name", "description", "weights", "bias"}
        for key in data:
            if key not in known:
                raise ConfigError(key, data[key], "known keys: " + ", ".join(sorted(known)), source)
        weights = data.get("weights", {})
        if not isinstance(weights, dict) or not weights:
            raise ConfigError("weights", weights, "a table {ARKit name = {AU key = coefficient}}", source)
        table: dict[str, dict[str, float]] = {}
        for out, terms in weights.items():
            name = _arkit(out, f"weights.{out}", source)
            if not isinstance(terms, dict):
                raise ConfigError(f"weights.{out}", terms, "a table {AU key = coefficient}", source)
            row = table.setdefault(name, {})
            for au, coef in terms.items():
                if au not in AU_INDEX:
                    raise ConfigError(f"weights.{out}.{au}", coef, "an AU key: " + ", ".join(AU_KEYS), source)
                row[au] = row.get(au, 0.0) + _number(coef, f"weights.{out}.{au}", source)
        bias: dict[str, float] = {}
        raw_bias = data.get("bias", {})
        if not isinstance(raw_bias, dict):
            raise ConfigError("bias", raw_bias, "a table {ARKit name = number}", source)
        for out, value in raw_bias.items():
            bias[_arkit(out, f"bias.{out}", source)] = _number(value, f"bias.{out}", source)
        name = data.get("name", "")
        desc = data.get("description", "")
        if not isinstance(name, str) or not isinstance(desc, str):
            raise ConfigError("name", name, "strings for name and description", source)
        return cls(name, table, bias, desc)

    def outputs(self) -> tuple[str, ...]:
        """The ARKit channels this mapping drives, in canonical channel order."""
        names = set(self.table) | set(self.bias)
        return tuple(n for n in channels.ARKIT_NAMES if n in names)

    def compile(self) -> CompiledMapping:
        return CompiledMapping(self)

    def to_toml(self) -> str:
        """The TOML text of this mapping (what ``faced fit`` writes)."""
        lines = []
        lines.append(f"name = {_toml_str(self.name)}")
        if self.description:
            lines.append(f"description = {_toml_str(self.description)}")
        lines += ["", "[weights]"]
        for out in self.outputs():
            terms = self.table.get(out, {})
            if terms:
                body = ", ".join(f"{au} = {_fmt(v)}" for au, v in terms.items())
                lines.append(f"{out} = {{ {body} }}")
        if any(v != 0 for v in self.bias.values()):
            lines += ["", "[bias]"]
            lines += [f"{out} = {_fmt(self.bias[out])}" for out in self.outputs()
                      if self.bias.get(out, 0.0) != 0]
        return "\n".join(lines) + "\n"


class CompiledMapping:
    """The mapping as arrays: ``apply(au_vector) -> (n_outputs,) weights in [0, 1]``."""

    def __init__(self, mapping: Mapping) -> None:
        self.mapping = mapping
        self.names: tuple[str, ...] = mapping.outputs()
        self.linear = LinearMap.from_table(mapping.table, AU_KEYS, self.names, mapping.bias)
        self.bias = self.linear.bias
        self.n = len(self.names)
        self.apply = self.linear.apply   # (n_aus,) AU vector -> (n_outputs,) weights in [0, 1]

    def dense(self) -> np.ndarray:
        """The (n_outputs, n_aus) matrix (for inspection and tests)."""
        return self.linear.matrix.copy()


def default_mapping() -> Mapping:
    return Mapping("default", {k: dict(v) for k, v in DEFAULT_TABLE.items()}, {}, DEFAULT_DESCRIPTION)


def search_dirs() -> list[Path]:
    """Where mapping names are looked up, in order (:mod:`faced.resources`)."""
    return resources.search_dirs("mappings")


def read_mapping(path: str | os.PathLike) -> Mapping:
    """Load a mapping TOML file (ConfigError when missing or invalid)."""
    p = Path(path)
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError as err:
        raise ConfigError("mapping", str(p), "an existing mapping TOML file") from err
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as err:
        raise ConfigError("mapping", str(p), f"a readable TOML file ({err})") from err
    m = Mapping.from_data(data, source=str(p))
    return m if m.name else Mapping(p.stem, m.table, m.bias, m.description)


def load_mapping(name: str) -> Mapping:
    """A mapping by name (searched in :func:`search_dirs`) or by path (``*.toml``)."""
    if name == "default" and resources.find("mappings", name) is None:
        return default_mapping()
    return read_mapping(resources.resolve("mappings", name, "mapping", builtin=("default",)))


def _arkit(name: str, path: str, source: str) -> str:
    canon = channels.canonical(name)
    if canon is None or canon not in channels.ARKIT_NAMES:
        raise ConfigError(path, name, "an ARKit blendshape name (eyeBlinkLeft, jawOpen, ...)", source)
    return canon


def _number(value: object, path: str, source: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ConfigError(path, value, "a finite number", source)
    return float(value)


def _fmt(v: float) -> str:
    return repr(round(float(v), 6))


def _toml_str(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'
