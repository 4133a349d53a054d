"""The lipsync source's commands (control endpoint, or OSC ``/faced/<name>/<command>``;
protocol/osc-lipsync.md): TTS engines and other lip-sync tools drive the mouth.

``viseme`` (an OVRLipSync viseme and weight), ``visemes`` (pairs), ``weights`` (ARKit
name/value pairs), ``energies`` (band energies through the paper's formulas), ``shapes``
(kiss, lipsClosed, jaw), ``release``, ``params`` and ``text`` (the text about to be
spoken: its phones are aligned to the recognised ones live,
:mod:`faced.core.lipsync_text`).  A command drives the mouth for ``command_hold_ms``
after it arrives, over the audio.  :class:`LipsyncCommands` is a mixin
of :class:`faced.sources.lipsync.LipsyncSource`.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass
from typing import Any, ClassVar

from faced import channels
from faced.core import lipsync as ls
from faced.core.frame import Sample
from faced.errors import ConfigError, ControlError

__all__ = ["LipsyncCommands"]


@dataclass
class _Command:
    sample: Sample
    via: str
    until: float


class LipsyncCommands:
    """Command handlers; the source provides ``options``, ``context``, ``mapping``,
    ``_params``, ``_analyser``, ``_state_lock``, ``_cmd``, ``count`` and ``name``."""

    kind: ClassVar[str]
    options: Any
    context: Any
    mapping: ls.LipsyncMapping
    name: str
    _params: ls.LipsyncParams
    _analyser: ls.LipsyncAnalyser | None
    _state_lock: threading.Lock
    _cmd: _Command | None
    _live: Any
    _pending_text: str | None

    count: Any                      # Source.count

    COMMANDS: ClassVar[dict[str, str]] = {
        "viseme": "{viseme, weight?}: one OVR viseme", "visemes": "{visemes: {viseme: weight}}: several visemes",
        "weights": "{weights: {ARKit name: value}}: mouth weights",
        "energies": "{energies: [3 or 4 band energies]}: Llorach's band energies",
        "shapes": "{kiss?, lipsClosed?, jaw?}: the lip-sync shapes",
        "release": "give the mouth back to the analysis",
        "params": "{threshold?, smoothness?, vocal_tract?}: change the analysis parameters",
        "text": "{text}: the text about to be spoken (aligned to the recognised phones)"}
    #: The named fields of each command (OSC sends ``args``, a list, instead; ``name`` picks the source).
    FIELDS: ClassVar[dict[str, frozenset[str]]] = {k: frozenset(v.split()) for k, v in {
        "viseme": "viseme weight", "visemes": "visemes", "weights": "weights", "energies": "energies",
        "shapes": "kiss lipsClosed jaw", "release": "", "params": "threshold smoothness vocal_tract",
        "text": "text"}.items()}

    def _command(self, name: str, args: dict[str, Any]) -> Any:
        handlers = {"viseme": self._cmd_viseme, "visemes": self._cmd_visemes, "weights": self._cmd_weights,
                    "energies": self._cmd_energies, "shapes": self._cmd_shapes,
                    "release": self._cmd_release, "params": self._cmd_params, "text": self._cmd_text}
        short = name.split(".", 1)[1] if name.startswith(f"{self.kind}.") or name.startswith(f"{self.name}.") \
            else name
        handler = handlers.get(short)
        if handler is None:
            return super()._command(name, args)  # type: ignore[misc]
        self.count("commands")
        unknown = sorted(set(args) - self.FIELDS[short] - {"args", "name"})
        if unknown and short != "params":   # a typo must not be ignored (params names its own)
            self.count("bad_commands")
            raise ControlError(f"{self.name}.{short}: unknown field(s) {unknown}; allowed: "
                               + (", ".join(sorted(self.FIELDS[short])) or "none"))
        try:
            return handler(args.get("args", []) if isinstance(args, dict) else [], args)
        except ConfigError as err:   # one form: the field's path, the value, what is allowed
            self.count("bad_commands")
            raise ControlError(f"{self.name}.{short}.{err.path}: got {err.value!r}; allowed: {err.allowed}") from err
        except ControlError as err:
            self.count("bad_commands")
            raise ControlError(f"{self.name}.{short}: {err}") from err


    def _drive(self, weights: dict[str, float], via: str, shapes: dict[str, float] | None = None) -> dict[str, Any]:
        now = self.context.clock()
        extra = {"via": via, "voice": True}
        if shapes is not None:
            extra["shapes"] = shapes
        sample = Sample.from_weights(weights, now, 1.0, extra)
        with self._state_lock:
            self._cmd = _Command(sample, via, now + self.options.command_hold_ms / 1000.0)
        return {"weights": {k: round(v, 4) for k, v in weights.items()}}

    def _cmd_viseme(self, pos: list[Any], named: dict[str, Any]) -> dict[str, Any]:
        if pos:
            if not 1 <= len(pos) <= 2:
                raise ConfigError("args", pos, "(s viseme, f weight) or (s viseme)")
            vis, w = pos[0], (pos[1] if len(pos) == 2 else 1.0)
        else:
            vis, w = named.get("viseme"), named.get("weight", 1.0)
        return self._drive(ls.viseme_weights({ls.ovr_viseme(vis): _unit(w, "weight")}), "viseme")

    def _cmd_visemes(self, pos: list[Any], named: dict[str, Any]) -> dict[str, Any]:
        if pos:
            if len(pos) % 2 or not pos:
                raise ConfigError("args", pos, "pairs (s viseme, f weight) ...")
            mix = {ls.ovr_viseme(pos[i]): _unit(pos[i + 1], f"visemes.{pos[i]}") for i in range(0, len(pos), 2)}
        else:
            raw = named.get("visemes")
            if not isinstance(raw, dict) or not raw:
                raise ConfigError("visemes", raw, "a map {viseme: weight}, not empty")
            mix = {ls.ovr_viseme(k): _unit(v, f"visemes.{k}") for k, v in raw.items()}
        return self._drive(ls.viseme_weights(mix), "visemes")

    def _cmd_weights(self, pos: list[Any], named: dict[str, Any]) -> dict[str, Any]:
        if pos:
            if len(pos) % 2 or not pos:
                raise ConfigError("args", pos, "pairs (s ARKit name, f value) ...")
            items = [(pos[i], pos[i + 1]) for i in range(0, len(pos), 2)]
        else:
            raw = named.get("weights")
            if not isinstance(raw, dict) or not raw:
                raise ConfigError("weights", raw, "a map {ARKit name: value}, not empty")
            items = list(raw.items())
        out = {}
        for n, v in items:
            canon = channels.canonical(n) if isinstance(n, str) else None
            if canon is None or channels.INDEX[canon] >= channels.N_ARKIT:
                raise ConfigError("weights", n, "an ARKit blendshape name (camelCase or _L/_R)")
            out[canon] = _unit(v, f"weights.{n}")
        return self._drive(out, "weights")

    def _cmd_energies(self, pos: list[Any], named: dict[str, Any]) -> dict[str, Any]:
        e = pos if pos else named.get("energies")
        if not isinstance(e, (list, tuple)) or len(e) not in (3, 4):
            raise ConfigError("energies", e, "3 band energies (500-700, 700-3000, 3000-6000 Hz) or 4 "
                              "(with 0-500 Hz first)")
        vals = [_finite(v, f"energy {i}") for i, v in enumerate(e)]
        if len(vals) == 3:
            vals = [0.0] + vals
        kiss, lc, jaw = ls.lip_shapes(vals)
        return self._drive(self.mapping.weights(kiss, lc, jaw), "energies",
                           {"kiss": kiss, "lipsClosed": lc, "jaw": jaw})

    def _cmd_shapes(self, pos: list[Any], named: dict[str, Any]) -> dict[str, Any]:
        if pos:
            if len(pos) != 3:
                raise ConfigError("args", pos, "(f kiss, f lipsClosed, f jaw)")
            k, c, j = pos
        else:
            k, c, j = named.get("kiss", 0.0), named.get("lipsClosed", 0.0), named.get("jaw", 0.0)
        k, c, j = _unit(k, "kiss"), _unit(c, "lipsClosed"), _unit(j, "jaw")
        return self._drive(self.mapping.weights(k, c, j), "shapes", {"kiss": k, "lipsClosed": c, "jaw": j})

    def _cmd_release(self, pos: list[Any], named: dict[str, Any]) -> dict[str, Any]:
        with self._state_lock:
            had = self._cmd is not None
            self._cmd = None
        return {"released": had}

    def _cmd_text(self, pos: list[Any], named: dict[str, Any]) -> dict[str, Any]:
        raw: list[Any] = pos if pos else [named.get("text")]
        allowed = "the text about to be spoken: a string with words, at most 10000 characters (OSC: s ...)"
        if not raw or not all(isinstance(x, str) for x in raw):
            raise ConfigError("text", raw if pos else raw[0], allowed)
        text = " ".join(str(x) for x in raw).strip()
        if not any(ch.isalpha() for ch in text) or len(text) > 10000:
            raise ConfigError("text", text[:60] + ("..." if len(text) > 60 else ""), allowed)
        if self.options.method == "energy":
            raise ControlError("text needs method 'phonemes' or 'both' (the energy layer has no phones); "
                               f"method is {self.options.method!r}")
        live = self._live
        if live is None or not live.uses_phones:
            self._pending_text = text
        else:
            live.set_text(text)
        return {"words": len(text.split()), "queued": True}

    def _cmd_params(self, pos: list[Any], named: dict[str, Any]) -> dict[str, Any]:
        keys = ("threshold", "smoothness", "vocal_tract")
        if pos:
            if len(pos) > 3:
                raise ConfigError("args", pos, "up to (f threshold, f smoothness, f vocal_tract)")
            vals = dict(zip(keys, pos))
        else:
            unknown = [k for k in named if k not in keys]
            if unknown:
                raise ControlError(f"unknown field(s) {unknown}; allowed: {', '.join(keys)}")
            vals = {k: named[k] for k in keys if k in named}
        vals = {k: _finite(v, k) for k, v in vals.items()}
        self._params = ls.with_params(self._params, **vals)
        an = self._analyser
        if an is not None:
            an.set_params(**vals)
        return {k: getattr(self._params, k) for k in keys}


def _finite(v: Any, what: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
        raise ConfigError(what, v, "a finite number")
    return float(v)


def _unit(v: Any, what: str) -> float:
    f = _finite(v, what)
    if not 0.0 <= f <= 1.0:
        raise ConfigError(what, v, "a number in 0 .. 1")
    return f
