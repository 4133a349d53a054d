"""Face rigs: expressions placed in a 2D space, blended by natural-neighbour weights.

Consumes: a rig (a name, a rectangular domain, and expressions, each a 2D position and a
map of ARKit channel weights in [0, 1]) and a point in the domain.  Emits: a channel
vector (``faced.channels``, length 59) that is the Sibson-weighted sum of the
expressions, plus each expression's influence (the pie of the paper's Fig. 5).

A rig file is TOML (faced/data/rigs/*.toml)::

    [rig]
    name = "emotions"               # optional, defaults to the file's stem
    bounds = [-1.0, -1.0, 1.0, 1.0] # x0, y0, x1, y1
    rest = "neutral"                # the expression the point rests on (spring-back)
    x_label = "valence"             # optional, for user interfaces
    y_label = "arousal"

    [expressions.happy]
    position = [0.95, 0.23]
    weights = { mouthSmileLeft = 0.8, mouthSmileRight = 0.8 }

Errors are :class:`faced.errors.ConfigError` naming the file and the key
(``expressions.happy.weights.mouthSmil``).  Loading and evaluation are pure (no
threads, no clock); finding a rig by name reads files only in ``load_rig``.
"""

from __future__ import annotations

import functools
import tomllib
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from faced import channels, resources
from faced.core.natural_neighbour import Method, NaturalNeighbours, SiteError
from faced.errors import ConfigError

__all__ = ["PACKAGE_RIGS", "Expression", "Rig", "load_rig", "parse_rig", "rig_dirs", "rig_names"]

#: Rigs shipped inside the package (package data, found by :mod:`faced.resources`).
PACKAGE_RIGS = resources.PACKAGE_DATA / "rigs"

_RIG_KEYS = {"name", "bounds", "rest", "x_label", "y_label", "description"}
_EXPR_KEYS = {"position", "weights", "description"}


@dataclass(frozen=True)
class Expression:
    """One predefined expression: a name, a 2D position and ``{ARKit channel: weight}``."""

    name: str
    position: tuple[float, float]
    weights: dict[str, float] = field(default_factory=dict)


class Rig:
    """A set of expressions and the natural-neighbour interpolation between them.

    ``evaluate(x, y)`` -> ``(values, influence)``: a length-59 channel vector (only the
    52 ARKit weights are set; ``mask`` says which channels a rig drives: all ARKit ones,
    so a rig is a complete base face) and one weight per expression, in order.
    """

    def __init__(self, name: str, expressions: Sequence[Expression],
                 bounds: tuple[float, float, float, float] = (-1.0, -1.0, 1.0, 1.0),
                 rest: str | None = None, method: Method = "grid", resolution: int = 64,
                 labels: tuple[str, str] = ("x", "y"), source: str | None = None) -> None:
        self.name = name
        x0, y0, x1, y1 = (float(b) for b in bounds)
        self.bounds = (x0, y0, x1, y1)
        self.labels = labels
        self.source = source
        self._expressions = list(expressions)
        if not self._expressions:
            raise ConfigError("expressions", {}, "at least one [expressions.NAME] table", source)
        names = [e.name for e in self._expressions]
        if rest is None:
            rest = "neutral" if "neutral" in names else names[0]
        if rest not in names:
            raise ConfigError("rig.rest", rest, "the name of one of the expressions: " + ", ".join(names), source)
        self.rest = rest
        self.mask = np.zeros(channels.N_CHANNELS, dtype=bool)
        self.mask[: channels.N_ARKIT] = True
        try:
            self._nn = NaturalNeighbours([e.position for e in self._expressions], self.bounds,
                                         method=method, resolution=resolution)
        except SiteError as err:
            raise ConfigError("expressions", {e.name: list(e.position) for e in self._expressions},
                              str(err), source) from err
        self._matrix = np.array([_vector(e) for e in self._expressions]).reshape(-1, channels.N_CHANNELS)

    # ---- reading -------------------------------------------------------------------------
    @property
    def expressions(self) -> list[Expression]:
        return list(self._expressions)

    @property
    def names(self) -> list[str]:
        return [e.name for e in self._expressions]

    @property
    def method(self) -> str:
        return self._nn.method

    def rest_point(self) -> tuple[float, float]:
        """The position of the rest expression (where ``absolute`` mode springs back to)."""
        return self.expression(self.rest).position

    def expression(self, name: str) -> Expression:
        for e in self._expressions:
            if e.name == name:
                return e
        raise ConfigError("expression", name, "one of " + ", ".join(self.names), self.source)

    def influence(self, x: float, y: float) -> dict[str, float]:
        """``{expression name: weight}`` at ``(x, y)``; the weights sum to 1."""
        return dict(zip(self.names, (float(w) for w in self._nn.weights(x, y))))

    def evaluate(self, x: float, y: float) -> tuple[np.ndarray, np.ndarray]:
        """``(values, weights)``: the blended channel vector and each expression's weight."""
        w = self._nn.weights(x, y)
        return w @ self._matrix, w

    def clamp(self, x: float, y: float) -> tuple[float, float]:
        """The point moved into the rig's domain."""
        x0, y0, x1, y1 = self.bounds
        return (min(max(float(x), x0), x1), min(max(float(y), y0), y1))

    # ---- editing (the grid is rebuilt, as in the paper) ------------------------------------
    def add(self, expression: Expression) -> None:
        if expression.name in self.names:
            raise ConfigError("name", expression.name, "a name not used yet (have: " + ", ".join(self.names) + ")")
        vec = _vector(expression)
        try:
            self._nn.add_site(*expression.position)
        except SiteError as err:
            raise ConfigError(f"expressions.{expression.name}.position", list(expression.position), str(err)) from err
        self._expressions.append(expression)
        self._matrix = np.vstack([self._matrix, vec])

    def move(self, name: str, x: float, y: float) -> None:
        i = self.names.index(self.expression(name).name)
        try:
            self._nn.move_site(i, x, y)
        except SiteError as err:
            raise ConfigError(f"expressions.{name}.position", [x, y], str(err)) from err
        e = self._expressions[i]
        self._expressions[i] = Expression(e.name, (float(x), float(y)), e.weights)

    def remove(self, name: str) -> None:
        i = self.names.index(self.expression(name).name)
        if name == self.rest:
            raise ConfigError("name", name, "an expression other than the rest expression " + repr(self.rest))
        self._nn.remove_site(i)
        del self._expressions[i]
        self._matrix = np.delete(self._matrix, i, axis=0)

    def describe(self) -> dict[str, Any]:
        """Plain data for status and user interfaces."""
        return {"name": self.name, "bounds": list(self.bounds), "rest": self.rest,
                "labels": list(self.labels), "method": self.method,
                "expressions": {e.name: {"position": list(e.position), "weights": dict(e.weights)}
                                for e in self._expressions}}


def _vector(e: Expression) -> np.ndarray:
    v = np.zeros(channels.N_CHANNELS)
    for name, value in e.weights.items():
        v[channels.INDEX[name]] = value
    return v


# ---- parsing ---------------------------------------------------------------------------

def _number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and np.isfinite(value)


def parse_expression(name: str, table: Any, source: str | None = None,
                     prefix: str = "expressions") -> Expression:
    """Validate one ``[expressions.NAME]`` table (also used by ``rig.expression.add``)."""
    path = f"{prefix}.{name}"
    if not isinstance(table, dict):
        raise ConfigError(path, table, "a table with 'position' and 'weights'", source)
    for key in table:
        if key not in _EXPR_KEYS:
            raise ConfigError(f"{path}.{key}", table[key],
                              "known keys: " + ", ".join(sorted(_EXPR_KEYS)) + " (unknown key)", source)
    pos = table.get("position")
    if pos is None:
        raise ConfigError(f"{path}.position", None, "a list of 2 numbers [x, y] (required)", source)
    if not (isinstance(pos, (list, tuple)) and len(pos) == 2 and all(_number(v) for v in pos)):
        raise ConfigError(f"{path}.position", pos, "a list of 2 numbers [x, y]", source)
    weights = table.get("weights")
    if weights is None:
        raise ConfigError(f"{path}.weights", None,
                          "a table of ARKit channel = weight in [0, 1] (required; {} for none)", source)
    if not isinstance(weights, dict):
        raise ConfigError(f"{path}.weights", weights, "a table of ARKit channel = weight in [0, 1]", source)
    out: dict[str, float] = {}
    for ch, value in weights.items():
        canon = channels.canonical(ch)
        if canon is None or canon not in channels.ARKIT_NAMES:
            raise ConfigError(f"{path}.weights.{ch}", value,
                              "an ARKit blendshape name (camelCase, or _L/_R spelling), "
                              "e.g. jawOpen, mouthSmileLeft", source)
        if not _number(value) or not 0.0 <= value <= 1.0:
            raise ConfigError(f"{path}.weights.{ch}", value, "a number in 0 .. 1", source)
        if canon in out:
            raise ConfigError(f"{path}.weights.{ch}", value, f"each channel once ({canon} is given twice)", source)
        out[canon] = float(value)
    return Expression(name, (float(pos[0]), float(pos[1])), out)


def parse_rig(data: dict[str, Any], source: str | None = None, default_name: str = "rig",
              method: Method = "grid", resolution: int = 64) -> Rig:
    """A :class:`Rig` from parsed TOML; ``source`` (the file) is named in every error."""
    for key in data:
        if key not in ("rig", "expressions"):
            raise ConfigError(key, data[key], "the tables [rig] and [expressions.NAME] (unknown key)", source)
    head = data.get("rig", {})
    if not isinstance(head, dict):
        raise ConfigError("rig", head, "a table", source)
    for key in head:
        if key not in _RIG_KEYS:
            raise ConfigError(f"rig.{key}", head[key],
                              "known keys: " + ", ".join(sorted(_RIG_KEYS)) + " (unknown key)", source)
    bounds = head.get("bounds", [-1.0, -1.0, 1.0, 1.0])
    if not (isinstance(bounds, list) and len(bounds) == 4 and all(_number(b) for b in bounds)
            and bounds[2] > bounds[0] and bounds[3] > bounds[1]):
        raise ConfigError("rig.bounds", bounds, "[x0, y0, x1, y1] with x1 > x0 and y1 > y0", source)
    name = head.get("name", default_name)
    if not isinstance(name, str) or not name:
        raise ConfigError("rig.name", name, "a non-empty string", source)
    exprs = data.get("expressions")
    if not isinstance(exprs, dict) or not exprs:
        raise ConfigError("expressions", exprs, "at least one [expressions.NAME] table", source)
    parsed = [parse_expression(n, t, source) for n, t in exprs.items()]
    x0, y0, x1, y1 = bounds
    seen: dict[tuple[float, float], str] = {}
    for e in parsed:
        x, y = e.position
        if not (x0 <= x <= x1 and y0 <= y <= y1):
            raise ConfigError(f"expressions.{e.name}.position", list(e.position),
                              f"a point inside rig.bounds x in [{x0:g}, {x1:g}], y in [{y0:g}, {y1:g}]", source)
        other = next((n for p, n in seen.items() if np.hypot(p[0] - x, p[1] - y) <= 1e-9 * max(x1 - x0, y1 - y0)), None)
        if other is not None:
            raise ConfigError(f"expressions.{e.name}.position", list(e.position),
                              f"a position no other expression has (expressions.{other} is already there)", source)
        seen[e.position] = e.name
    rest = head.get("rest")
    labels = (str(head.get("x_label", "x")), str(head.get("y_label", "y")))
    return Rig(name, parsed, tuple(bounds), rest=rest, method=method, resolution=resolution,
               labels=labels, source=source)


# ---- finding rigs ----------------------------------------------------------------------

def rig_dirs(extra: Iterable[str | Path] = ()) -> list[Path]:
    """Where rigs are looked up by name: ``extra`` first, then :mod:`faced.resources`'
    folders (user config, /etc, the package's own rigs)."""
    return resources.search_dirs("rigs", extra)


def rig_names(extra: Iterable[str | Path] = ()) -> list[str]:
    """Every rig name found in the search directories."""
    return resources.names("rigs", extra)


def rig_file(name_or_path: str, extra_dirs: Iterable[str | Path] = ()) -> Path:
    """The file of a rig given by name (searched in ``extra_dirs``, then the package) or
    by path; ConfigError naming the rigs there are when there is none."""
    extra_dirs = tuple(extra_dirs)
    candidate = Path(name_or_path).expanduser()
    if name_or_path.endswith(".toml") or candidate.is_file() or "/" in name_or_path:
        path = candidate
        if not path.is_file():
            raise ConfigError("rig", name_or_path, "an existing rig file (.toml) or a rig name: "
                              + ", ".join(rig_names(extra_dirs)))
    else:
        found = next((d / f"{name_or_path}.toml" for d in rig_dirs(extra_dirs)
                      if (d / f"{name_or_path}.toml").is_file()), None)
        if found is None:
            raise ConfigError("rig", name_or_path, "a rig name (" + ", ".join(rig_names(extra_dirs)) +
                              ") or a path to a rig file; searched " + ", ".join(str(d) for d in rig_dirs(extra_dirs)))
        path = found
    return path


def check_rig(name_or_path: str, extra_dirs: Iterable[str | Path] = ()) -> None:
    """Raise ConfigError unless the rig loads; a file checked before and unchanged since
    (same size and modification time) is not parsed again, so a reload stays cheap."""
    path = rig_file(name_or_path, extra_dirs)
    try:
        st = path.stat()
    except OSError as err:
        raise ConfigError("rig", str(path), f"a readable file ({err.strerror})") from err
    _check_rig_file(str(path), st.st_mtime_ns, st.st_size)


@functools.lru_cache(maxsize=64)
def _check_rig_file(path: str, mtime_ns: int, size: int) -> None:
    load_rig(path, method="exact")


def load_rig(name_or_path: str, extra_dirs: Iterable[str | Path] = (), method: Method = "grid",
             resolution: int = 64) -> Rig:
    """Load a rig by name (searched in ``extra_dirs``, then the package) or by file path."""
    path = rig_file(name_or_path, extra_dirs)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as err:
        raise ConfigError("<file>", str(path), f"valid TOML ({err})", str(path)) from err
    except OSError as err:
        raise ConfigError("rig", str(path), f"a readable file ({err.strerror})") from err
    return parse_rig(data, source=str(path), default_name=path.stem, method=method, resolution=resolution)
