"""The ``constant`` source: a fixed expression from the config, changeable at run time.

Consumes its ``weights`` option and ``constant.set`` control requests; emits those
channels (and nothing else) on every tick.  With no weights it covers no channel.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

from faced import channels
from faced.core.frame import Sample
from faced.errors import ControlError
from faced.schema import opt
from faced.sources.base import Source


@dataclass(frozen=True)
class ConstantOptions:
    weights: dict[str, float] = opt({}, "channel name -> value (weights in [0, 1], angles in degrees)")

    def __post_init__(self) -> None:
        check_weights(self.weights, "weights")


def check_weights(weights: dict, path: str) -> dict[str, float]:
    """Canonical ``{name: value}``; ControlError/ConfigError naming the bad entry."""
    from faced.errors import ConfigError

    out = {}
    for name, value in weights.items():
        canon = channels.canonical(str(name))
        if canon is None:
            raise ConfigError(f"{path}.{name}", value, "a channel name (ARKit camelCase, _L/_R spellings, "
                              "headYaw/headPitch/headRoll, eyeYaw*/eyePitch*)")
        if not isinstance(value, (int, float)) or isinstance(value, bool):
            raise ConfigError(f"{path}.{name}", value, "a number")
        i = channels.INDEX[canon]
        lo, hi = channels.LOWER[i], channels.UPPER[i]
        if not lo <= value <= hi:
            raise ConfigError(f"{path}.{name}", value, f"a number in {lo:g} .. {hi:g}")
        out[canon] = float(value)
    return out


class ConstantSource(Source):
    kind = "constant"
    Options = ConstantOptions
    LAYER_DEFAULTS = {"priority": 40, "fade_ms": 150.0}

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._weights_lock = threading.Lock()
        self._weights = check_weights(self.options.weights, "weights")
        self._rebuild()

    def _rebuild(self) -> None:
        base = Sample.from_weights(self._weights, 0.0)
        self._values, self._mask = base.values, base.mask

    def _sample_at(self, now: float) -> Sample | None:
        if not self._weights:
            return None
        return Sample(self._values, self._mask, now, 1.0)

    def set_weights(self, weights: dict, replace: bool = False) -> dict[str, float]:
        from faced.errors import ConfigError

        try:
            new = check_weights(weights, "weights")
        except ConfigError as err:
            raise ControlError(f"constant.set.{err.path}: got {err.value!r}; allowed: {err.allowed}") from err
        with self._weights_lock:
            self._weights = new if replace else {**self._weights, **new}
            self._rebuild()
            out = dict(self._weights)
        self.context.notify(self.name)  # published at once, not at the next tick
        return out

    COMMANDS = {"set": "{weights: {channel: value}, replace?}: set constant weights",
                "clear": "clear every constant weight"}

    def _command(self, name: str, args: dict) -> object:
        fields = {"set": {"weights", "replace", "name", "args"}, "clear": {"name", "args"}}.get(name.split(".")[-1])
        if fields is not None and set(args) - fields:   # a typo ('replcae') must not be ignored
            raise ControlError(f"constant.{name.split('.')[-1]}: unknown field(s) {sorted(set(args) - fields)}; "
                               f"allowed: {', '.join(sorted(fields - {'args'}))}")
        if name in ("set", "constant.set"):
            w = args.get("weights")
            if w is None and "args" in args:  # OSC: /faced/constant/set s f [s f ...]
                a = args["args"]
                if len(a) % 2 or not all(isinstance(a[i], str) for i in range(0, len(a), 2)):
                    raise ControlError(f"constant.set.args: got {a!r}; allowed: name/value pairs "
                                       "(s channel, f value) ...")
                w = {a[i]: a[i + 1] for i in range(0, len(a), 2)}
            if not isinstance(w, dict):
                raise ControlError(f"constant.set.weights: got {w!r}; allowed: a map of channel -> value")
            return {"weights": self.set_weights(w, bool(args.get("replace", False)))}
        if name in ("clear", "constant.clear"):
            return {"weights": self.set_weights({}, replace=True)}
        return super()._command(name, args)

    def _health(self) -> dict:
        return {"weights": dict(self._weights)}


SOURCE = ConstantSource


__all__ = ["ConstantOptions", "check_weights", "ConstantSource", "SOURCE"]
