"""The ``rig`` source: the valence-arousal face rig (or any rig), steered by a gamepad.

Consumes: a rig file (``faced.core.rig``), HID input reports from the first gamepad found
(``faced.devices.hid``, on the adapter's thread), and control requests (``rig.point``,
``rig.switch``, ``rig.expression.add/move/remove``, ``rig.hold``, ``rig.state``,
``rig.hid_report``) also reachable over OSC (``/faced/rig/point f f``).  Emits: on every
tick, the Sibson blend of the rig's expressions at the current point (all 52 ARKit
channels: a complete base face), with the point and each expression's influence in
``Sample.extra`` and in ``status`` (the pie of the paper's Fig. 5).

The seam for tests and recordings is :meth:`RigSource.feed_report`: the hidapi read
thread calls it with each report and the device's decoder; the control command
``rig.hid_report`` (``{"hex": "01 80 80 ...", "profile": "dualshock4"}``, or
``"profile": "generic"`` with ``"descriptor": HEX``) calls it from a running daemon.

Buttons map to actions (``buttons = { r1 = { cmd = "rig.switch", name = "next" } }``):
actions whose ``cmd`` starts with ``rig.`` act on this source (``rig.switch`` with a name
or ``next``/``prev``, ``rig.neutral``, ``rig.hold`` with an ``expression`` while the button
is held, ``rig.point`` with ``x``/``y``); any other ``cmd`` is a control request run through
the runtime (``source.enable``/``source.disable`` with ``name``, ``calibrate``, ...).
"""

from __future__ import annotations

import logging
import threading
from typing import Any

from faced.core.frame import Sample
from faced.core.rig import Rig, load_rig, parse_expression, rig_names
from faced.core.stick import StickMapper, StickShaper
from faced.devices.hid.profiles import Decoder, ReportError, make_decoder
from faced.devices.hid.state import GamepadState
from faced.errors import ConfigError, ControlError, DeviceError, FacedError
from faced.sources.base import Source
from faced.sources._rig_options import COMMAND_FIELDS, DEFAULT_BUTTONS, NAME_ALIASES, RigOptions, hex_text

__all__ = ["DEFAULT_BUTTONS", "SOURCE", "RigOptions", "RigSource"]

log = logging.getLogger("faced.source.rig")

def _floats(args: dict, cmd: str, *keys: str) -> tuple[float, float]:
    """(x, y) from ``{"x", "y"}``, ``{"point": [x, y]}`` or OSC's ``{"args": [x, y]}``."""
    v: Any
    if "args" in args and isinstance(args["args"], list):
        v = args["args"]
    elif "point" in args or "position" in args:
        v = args.get("point", args.get("position"))
    else:
        v = [args.get(keys[0]), args.get(keys[1])]
    try:
        if not isinstance(v, (list, tuple)) or len(v) != 2 or any(isinstance(a, bool) for a in v):
            raise TypeError
        return float(v[0]), float(v[1])
    except (TypeError, ValueError):
        raise ControlError(f"{cmd}: got {args!r}; allowed: two numbers x, y (as x=, y=, point=[x, y] or "
                           "args [x, y])") from None


class RigSource(Source):
    kind = "rig"
    Options = RigOptions
    COMMANDS = {
        "point": "{x, y} or [x, y]: steer to a point (valence, arousal)",
        "switch": "{name or rig}: switch to another rig (a rig name, a rig file, next or prev; with rig, name "
                  "may pick the rig source)",
        "neutral": "back to the neutral point",
        "hold": "{expression?}: hold one of the rig's expressions (none or empty: release)",
        "state": "the rig's state", "rigs": "the rigs available",
        "expression.add": "{name or expression, x, y, weights}: add an expression",
        "expression.move": "{name or expression, x, y}: move an expression",
        "expression.remove": "{name or expression}: remove one",
        "hid_report": "{hex, profile?, descriptor?}: feed one HID report (its bytes in hex) as if from the "
                      "gamepad; profile: dualshock4, dualsense, switch-pro, xbox-bt or generic (with the "
                      "descriptor in hex); without one, the attached pad's decoder",
    }
    LAYER_DEFAULTS = {"priority": -100, "mask": ["all", "!head", "!gaze"], "fade_ms": 250.0, "stale_ms": 1000.0}

    def __init__(self, *a: Any, **kw: Any) -> None:
        super().__init__(*a, **kw)
        self._state_lock = threading.RLock()
        self._rig: Rig | None = None
        self._mapper: StickMapper | None = None
        self._driver = "start"
        self._hold: tuple[str, str] | None = None    # (button, expression)
        self._stick = (0.0, 0.0)
        self._buttons: frozenset[str] = frozenset()
        self._gamepad: dict | None = None
        self._decoder: Decoder | None = None
        self._replay_decoders: dict[tuple[str, str], Decoder] = {}
        self._reader: Any = None
        self._last_tick: float | None = None
        self._cache: tuple[Any, ...] | None = None
        self._errors_logged: set[str] = set()
        self._detach_note = ""

    # ---- lifecycle -----------------------------------------------------------------------
    def _open(self) -> None:
        o = self.options
        rig = load_rig(o.rig, o.rig_dirs, o.method, o.resolution)
        with self._state_lock:
            self._install(rig, tuple(o.point) if o.point else None)
        if o.gamepad == "none":
            return
        from faced.devices.hid.hidapi_adapter import HidGamepadReader

        self._reader = HidGamepadReader(o.gamepad, self._on_report, self._on_attach, self._on_detach,
                                        self._on_waiting, poll_s=o.poll_s)
        self._set_state("waiting", "looking for a gamepad")
        self._reader.start()

    def _close(self) -> None:
        if self._reader is not None:
            self._reader.stop()
            self._reader = None

    def _install(self, rig: Rig, point: tuple[float, float] | None = None) -> None:
        o = self.options
        shaper = StickShaper(o.dead_zone, o.outer, o.curve)
        self._rig = rig
        self._mapper = StickMapper(rig.bounds, rig.rest_point(), shaper, o.stick_mode, o.speed)
        if point is not None:
            self._mapper.reset(rig.clamp(*point))
        self._hold = None
        self._cache = None

    # ---- hidapi callbacks ------------------------------------------------------------------
    def _on_attach(self, info: dict) -> None:
        self._detach_note = ""
        with self._state_lock:
            self._gamepad = info
            self._stick = (0.0, 0.0)
            self._buttons = frozenset()
        self.count("attached")
        self._set_state("ok", f"gamepad {info['product']} ({info['id']}, {info['profile']}, {info['bus']})")

    def _on_detach(self, reason: str) -> None:
        with self._state_lock:
            self._gamepad = None
            self._decoder = None
            self._stick = (0.0, 0.0)
            self._buttons = frozenset()
            self._hold = None
            if self.options.on_disconnect == "neutral" and self._mapper is not None:
                self._mapper.reset()
                self._driver = "disconnect"
        self.count("detached")
        what = "back to neutral" if self.options.on_disconnect == "neutral" else "holding the last point"
        self._detach_note = f"{reason}; {what}"
        self._set_state("waiting", f"{self._detach_note}; polling for a gamepad")

    def _on_waiting(self, message: str) -> None:
        note = self._detach_note
        self._set_state("waiting", f"{message} (last: {note})" if note else message)

    def _on_report(self, report: bytes, decoder: Decoder) -> None:
        self._decoder = decoder
        self.feed_report(report, decoder)

    # ---- the seam: one raw HID input report ----------------------------------------------
    def feed_report(self, report: bytes, decoder: Decoder | None = None) -> GamepadState | None:
        """Decode one input report and apply it (stick, buttons).  Bad reports (short,
        unknown report ID, bad CRC, garbage) are ignored and counted, never raised."""
        dec = decoder or self._decoder
        if dec is None:
            self.count("reports_no_decoder")
            return None
        try:
            state = dec.decode(report)
        except ReportError as err:
            self.count(f"reports_{err.reason}")
            self._log_once(err.reason, str(err))
            return None
        except (IndexError, ValueError, TypeError) as err:
            self.count("reports_garbage")
            self._log_once("garbage", f"{dec.label}: undecodable report ({len(report)} bytes): {err}")
            return None
        if state is None:
            self.count("reports_without_input")
            return None
        self.count("reports")
        self._apply(state)
        self.context.notify(self.name)  # a stick move is published at once
        return state

    def _log_once(self, key: str, message: str) -> None:
        if key not in self._errors_logged:
            self._errors_logged.add(key)
            log.warning("source %s: %s (further ones are only counted)", self.name, message)

    def _apply(self, state: GamepadState) -> None:
        actions: list[tuple[str, dict[str, str], bool]] = []
        with self._state_lock:
            self._stick = state.stick(self.options.stick)
            m = self._mapper
            if m is not None and self.options.stick_mode == "absolute":
                moved = m.shaper(*self._stick) != (0.0, 0.0)
                if moved or self._driver == "stick":
                    m.update(*self._stick, 0.0)
                    self._driver = "stick"
            pressed, released = state.buttons - self._buttons, self._buttons - state.buttons
            self._buttons = state.buttons
            for b, action in self.options.buttons.items():
                if b in pressed:
                    actions.append((b, action, True))
                elif b in released and action.get("cmd") == "rig.hold":
                    actions.append((b, action, False))
        for button, action, down in actions:
            self._run_action(button, action, down)

    def _run_action(self, button: str, action: dict[str, str], down: bool) -> None:
        cmd = action["cmd"]
        args = {k: v for k, v in action.items() if k != "cmd"}
        try:
            if cmd == "rig.hold":
                with self._state_lock:
                    if down:
                        self._live_rig.expression(args.get("expression", ""))  # check it exists
                        self._hold = (button, args.get("expression", ""))
                    elif self._hold is not None and self._hold[0] == button:
                        self._hold = None
                    self._cache = None
            elif cmd.startswith("rig."):
                self._command(cmd, args)
            else:
                reply = self.context.request(cmd, args)
                if not reply.get("ok", False):
                    raise ControlError(str(reply.get("error", reply)))
            self.count("actions")
        except (FacedError, KeyError, ValueError) as err:
            self.count("action_errors")
            log.warning("source %s: button %s -> %s failed: %s", self.name, button, cmd, err)

    # ---- ticks -----------------------------------------------------------------------------
    def _sample_at(self, now: float) -> Sample | None:
        with self._state_lock:
            rig, m = self._rig, self._mapper
            if rig is None or m is None:
                return None
            dt = 0.0 if self._last_tick is None else min(max(now - self._last_tick, 0.0), 0.1)
            self._last_tick = now
            if self.options.stick_mode == "latched" and m.shaper(*self._stick) != (0.0, 0.0):
                m.update(*self._stick, dt)
                self._driver = "stick"
            point = rig.expression(self._hold[1]).position if self._hold else m.point
            key = (id(rig), point, self._hold)
            if self._cache is None or self._cache[0] != key:
                values, w = rig.evaluate(*point)
                influence = {n: round(float(x), 4) for n, x in zip(rig.names, w) if x >= 5e-5}
                extra = {"rig": rig.name, "point": [round(point[0], 4), round(point[1], 4)],
                         "influence": influence}
                if self._hold:
                    extra["hold"] = self._hold[1]
                self._cache = (key, values, extra)
            _, values, extra = self._cache
        return Sample(values, rig.mask, now, 1.0, extra)

    # ---- commands ---------------------------------------------------------------------------
    def _command(self, name: str, args: dict[str, Any]) -> Any:
        cmd = name[4:] if name.startswith("rig.") else name
        handler = {
            "point": self._cmd_point, "switch": self._cmd_switch, "neutral": self._cmd_neutral,
            "hold": self._cmd_hold, "state": self._cmd_state, "rigs": self._cmd_rigs,
            "expression.add": self._cmd_add, "expression.move": self._cmd_move,
            "expression.remove": self._cmd_remove, "hid_report": self._cmd_hid_report,
        }.get(cmd)
        alias = NAME_ALIASES.get(cmd)
        if alias is not None and alias in args:   # rig.switch {rig}: the rig, and 'name' may pick the source
            if args.get("name", self.name) != self.name:
                raise ControlError(f"rig.{cmd}: got name = {args['name']!r} and {alias} = {args[alias]!r}; allowed: "
                                   f"one of them (the {alias}), or name = this source's name {self.name!r}")
            args = {**{k: v for k, v in args.items() if k not in ("name", alias)}, "name": args[alias]}
        elif args.get("name") == self.name and "name" not in COMMAND_FIELDS.get(cmd, {"name"}):
            args = {k: v for k, v in args.items() if k != "name"}   # 'name' picking this source (protocol/README)
        unknown = sorted(set(args) - COMMAND_FIELDS.get(cmd, set()) - {"args"})   # "args": OSC's arguments
        if handler is not None and unknown:
            raise ControlError(f"rig.{cmd}: unknown field(s) {unknown}; allowed: "
                               + (", ".join(sorted(COMMAND_FIELDS[cmd])) or "none"))
        if handler is None:
            raise ControlError(f"source {self.name!r} (rig) has no command {name!r}; commands: rig.point, "
                               "rig.switch, rig.neutral, rig.hold, rig.state, rig.rigs, rig.expression.add, "
                               "rig.expression.move, rig.expression.remove, rig.hid_report")
        if self._rig is None:
            raise ControlError(f"source {self.name!r} is not running (state {self._state})")
        out = handler(args)
        self.context.notify(self.name)
        return out

    @property
    def _live_rig(self) -> Rig:
        """The running rig (commands are refused before the source runs, so it is there)."""
        if self._rig is None:
            raise ControlError(f"source {self.name!r} is not running (state {self._state})")
        return self._rig

    @property
    def _live_mapper(self) -> StickMapper:
        if self._mapper is None:
            raise ControlError(f"source {self.name!r} is not running (state {self._state})")
        return self._mapper

    def _cmd_point(self, args: dict) -> dict:
        x, y = _floats(args, "rig.point", "x", "y")
        with self._state_lock:
            self._live_mapper.reset(self._live_rig.clamp(x, y))
            self._driver = "command"
            self._cache = None
        return self._cmd_state({})

    def _cmd_neutral(self, args: dict) -> dict:
        with self._state_lock:
            self._live_mapper.reset()
            self._driver = "command"
            self._cache = None
        return self._cmd_state({})

    def _cmd_hold(self, args: dict) -> dict:
        expr = args.get("expression") or (args.get("args") or [None])[0]
        with self._state_lock:
            if expr in (None, "", "none"):
                self._hold = None
            else:
                try:
                    self._live_rig.expression(str(expr))
                except ConfigError as err:
                    raise ControlError(f"rig.hold.expression: got {expr!r}; allowed: {err.allowed}") from err
                self._hold = ("command", str(expr))
            self._cache = None
        return self._cmd_state({})

    def _cmd_rigs(self, args: dict) -> dict:
        return {"rigs": rig_names(self.options.rig_dirs), "cycle": list(self.options.rigs),
                "current": self._live_rig.name}

    def _cmd_switch(self, args: dict) -> dict:
        target = args.get("name") or (args.get("args") or [None])[0]
        if not isinstance(target, str) or not target:
            raise ControlError(f"rig.switch.name: got {target!r}; allowed: a rig name, a rig file, 'next' or "
                               "'prev' (as name or rig)")
        cycle = list(self.options.rigs) or [self._live_rig.name]
        if target in ("next", "prev"):
            i = cycle.index(self._live_rig.name) if self._live_rig.name in cycle else -1
            target = cycle[(i + (1 if target == "next" else -1)) % len(cycle)]
        try:
            rig = load_rig(target, self.options.rig_dirs, self.options.method, self.options.resolution)
        except ConfigError as err:
            raise ControlError(f"rig.switch.name: got {target!r}; allowed: {err.allowed}") from err
        with self._state_lock:
            self._install(rig)
            self._driver = "switch"
        self.count("rig_switches")
        return self._cmd_state({})

    def _cmd_add(self, args: dict) -> dict:
        name = args.get("name")
        if not isinstance(name, str) or not name:
            raise ControlError(f"rig.expression.add: give name, position [x, y] and weights {{...}}; got {args!r}")
        table = {k: v for k, v in args.items() if k in ("position", "weights")}
        if "position" not in table and "x" in args:
            table["position"] = list(_floats(args, "rig.expression.add", "x", "y"))
        table.setdefault("weights", {})
        try:
            expr = parse_expression(name, table, prefix="rig.expression.add")
            with self._state_lock:
                self._live_rig.add(expr)
                self._cache = None
        except ConfigError as err:
            raise ControlError(str(err)) from err
        return self._cmd_state({})

    def _cmd_move(self, args: dict) -> dict:
        name = args.get("name")
        x, y = _floats({k: v for k, v in args.items() if k != "name"}, "rig.expression.move", "x", "y")
        try:
            with self._state_lock:
                self._live_rig.move(str(name), x, y)
                self._cache = None
        except ConfigError as err:
            raise ControlError(f"rig.expression.move: {err}") from err
        return self._cmd_state({})

    def _cmd_remove(self, args: dict) -> dict:
        name = args.get("name") or (args.get("args") or [None])[0]
        try:
            with self._state_lock:
                self._live_rig.remove(str(name))
                if self._hold and self._hold[1] == name:
                    self._hold = None
                self._cache = None
        except ConfigError as err:
            raise ControlError(f"rig.expression.remove: {err}") from err
        return self._cmd_state({})

    def _cmd_hid_report(self, args: dict) -> dict:
        raw = hex_text(args.get("hex") or (args.get("args") or [None])[0], "hex")
        try:
            report = bytes.fromhex(raw.replace(":", " "))
        except ValueError as err:
            raise ControlError(f"rig.hid_report: hex {raw[:40]!r}...: {err}") from err
        profile = args.get("profile")
        decoder = None
        if profile is not None:
            desc_hex = hex_text(args.get("descriptor", ""), "descriptor")
            key = (str(profile), desc_hex)
            decoder = self._replay_decoders.get(key)
            if decoder is None:
                try:
                    descriptor = bytes.fromhex(desc_hex) if desc_hex else None
                except ValueError as err:
                    raise ControlError(f"rig.hid_report: descriptor {desc_hex[:40]!r}: {err}; allowed: the "
                                       "report descriptor's bytes in hex") from err
                try:
                    decoder = make_decoder(str(profile), descriptor, f"replayed {profile} pad")
                except (ValueError, DeviceError) as err:
                    raise ControlError(f"rig.hid_report: {err}") from err
                self._replay_decoders[key] = decoder
        before = dict(self.health()["counters"])
        state = self.feed_report(report, decoder)
        if state is None:
            after = self.health()["counters"]
            reason = next((k for k in after if after[k] != before.get(k)), "ignored")
            return {"accepted": False, "reason": reason}
        return {"accepted": True, "state": state.as_dict(), **self._cmd_state({})}

    def _cmd_state(self, args: dict) -> dict:
        with self._state_lock:
            rig, m = self._live_rig, self._live_mapper
            point = rig.expression(self._hold[1]).position if self._hold else m.point
            return {"rig": rig.name, "point": [point[0], point[1]], "influence": rig.influence(*point),
                    "hold": self._hold[1] if self._hold else None, "driver": self._driver,
                    "stick_mode": self.options.stick_mode, "gamepad": self._gamepad, "rest": rig.rest,
                    "bounds": list(rig.bounds), "labels": list(rig.labels),
                    "expressions": {e.name: list(e.position) for e in rig.expressions}}

    def _health(self) -> dict[str, Any]:
        with self._state_lock:
            if self._rig is None or self._mapper is None:
                return {"rig": None}
            point = self._rig.expression(self._hold[1]).position if self._hold else self._mapper.point
            infl = {n: round(w, 4) for n, w in self._rig.influence(*point).items() if w >= 5e-5}
            return {"rig": self._rig.name, "point": [round(point[0], 4), round(point[1], 4)],
                    "influence": infl, "hold": self._hold[1] if self._hold else None,
                    "gamepad": self._gamepad, "stick_mode": self.options.stick_mode}


SOURCE = RigSource
