"""The ``external`` source: weights received from other programs over OSC (VMC).

Consumes ``/VMC/Ext/Blend/Val (s, f)`` messages, which it collects, and
``/VMC/Ext/Blend/Apply``, which commits the collected values as one sample (the VMC
rule); ``/VMC/Ext/Bone/Pos "Head"`` sets the head rotation.  The OSC input adapter
(faced/runtime/osc_input.py) parses packets and sends each datagram's VMC data as one
``vmc`` command (blend, apply and bone operations in order).  Names are canonicalised
(ARKit camelCase or ``_L``/``_R``); an unknown name is counted and reported in status,
never published.

Default layer: priority 45 (above the webcam and rig, below faced's own lip-sync), all
channels, so a lip-sync tool or a TTS engine sending the mouth over VMC drives the mouth
and leaves the rest of the face to the layers below.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np

from faced import channels
from faced.core.frame import Sample
from faced.errors import ControlError
from faced.schema import opt
from faced.sources.base import Source


@dataclass(frozen=True)
class ExternalOptions:
    accept_head: bool = opt(True, "take the Head bone rotation from /VMC/Ext/Bone/Pos")
    apply_required: bool = opt(True, "values take effect on /VMC/Ext/Blend/Apply (VMC rule); false: at once")


def _number(x: object) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


class ExternalSource(Source):
    kind = "external"
    Options = ExternalOptions
    LAYER_DEFAULTS = {"priority": 45, "fade_ms": 200.0, "stale_ms": 500.0}

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._pending_lock = threading.Lock()
        self._pending: dict[int, float] = {}
        self._current: dict[int, float] = {}
        self._unknown: dict[str, int] = {}

    def _open(self) -> None:
        self._pending = {}
        self._current = {}
        self._unknown = {}

    def blend(self, name: str, value: float, t: float) -> bool:
        """One Blend/Val; returns False (and counts) for an unknown name."""
        canon = channels.canonical(name)
        if canon is None or channels.INDEX[canon] >= channels.N_ARKIT:
            self.count("unknown_names")
            with self._pending_lock:
                if len(self._unknown) < 64 or name in self._unknown:
                    self._unknown[name] = self._unknown.get(name, 0) + 1
            return False
        with self._pending_lock:
            self._pending[channels.INDEX[canon]] = min(1.0, max(0.0, float(value)))
        if not self.options.apply_required:
            self.apply(t)
        return True

    def bone(self, bone: str, quat_unity: tuple[float, float, float, float], t: float) -> None:
        if bone != "Head" or not self.options.accept_head:
            return
        yaw, pitch, roll = channels.quat_to_euler(channels.unity_to_gltf_quat(quat_unity))
        with self._pending_lock:
            for name, v in zip(channels.HEAD_NAMES, (yaw, pitch, roll)):
                self._pending[channels.INDEX[name]] = v

    def apply(self, t: float) -> None:
        """Commit the collected values as one sample."""
        with self._pending_lock:
            self._current.update(self._pending)
            self._pending.clear()
            if not self._current:
                return
            idx = np.fromiter(self._current.keys(), dtype=np.intp)
            vals = np.fromiter(self._current.values(), dtype=float)
        values = np.zeros(channels.N_CHANNELS)
        mask = np.zeros(channels.N_CHANNELS, dtype=bool)
        values[idx] = vals
        mask[idx] = True
        self._push(Sample(values, mask, t, 1.0))
        self.count("applied")

    COMMANDS = {"vmc": "{ops: [[\"blend\", name, value] | [\"apply\"] | [\"bone\", name, qx, qy, qz, qw]]}: "
                       "VMC data in order (the OSC input sends one per datagram)"}

    def _command(self, name: str, args: dict) -> object:
        ops = args.get("ops")
        if set(args) - {"ops"} - ({"name"} if args.get("name") == self.name else set()):
            raise ControlError(f"{self.name}.vmc: takes {{ops: [...]}}, got keys {sorted(args)!r}")
        if not isinstance(ops, list):   # it said 'got keys ['ops']' for ops = "x"
            raise ControlError(f"{self.name}.vmc.ops: got {repr(ops)[:80]}; allowed: a list of ops "
                               "([\"blend\", name, value], [\"apply\"], [\"bone\", name, qx, qy, qz, qw])")
        for i, op in enumerate(ops):   # all checked first: a refused request changes nothing
            ok = isinstance(op, list) and op and isinstance(op[0], str)
            kind = op[0] if ok else None
            if kind == "bone" and len(op) == 6 and isinstance(op[1], str) and all(_number(x) for x in op[2:]):
                if sum(float(x) * float(x) for x in op[2:]) < 1e-12:
                    raise ControlError(f"{self.name}.vmc: ops[{i}]: bone {op[1]!r}: the quaternion (0, 0, 0, 0) is "
                                       "not a rotation; allowed: a non-zero quaternion (qx, qy, qz, qw)")
            elif not ((kind == "blend" and len(op) == 3 and isinstance(op[1], str) and _number(op[2]))
                      or (kind == "apply" and len(op) == 1)):
                raise ControlError(f"{self.name}.vmc: ops[{i}]: got {op!r}; allowed: [\"blend\", name, value], "
                                   "[\"apply\"] or [\"bone\", name, qx, qy, qz, qw]")
        t = self.context.clock()
        unknown: list[str] = []
        for op in ops:
            if op[0] == "blend":
                if not self.blend(op[1], float(op[2]), t):
                    unknown.append(op[1])
            elif op[0] == "apply":
                self.apply(t)
            else:
                self.bone(op[1], (float(op[2]), float(op[3]), float(op[4]), float(op[5])), t)
        return {"unknown": unknown}

    def _health(self) -> dict:
        with self._pending_lock:
            return {"unknown_names": dict(self._unknown)}


SOURCE = ExternalSource


__all__ = ["ExternalOptions", "ExternalSource", "SOURCE"]
