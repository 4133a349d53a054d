"""Options of the ``rig`` source (``[sources.rig]``): the rig and the rigs cycled through,
the natural-neighbour method, the gamepad selector, stick shaping, and the button ->
action table, validated at construction (rigs are loaded once, cheaply, to check them).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

from faced.core.rig import check_rig
from faced.devices.hid.profiles import PROFILES
from faced.devices.hid.state import POSITIONAL
from faced.errors import ConfigError, ControlError
from faced.schema import opt

__all__ = ["COMMAND_FIELDS", "DEFAULT_BUTTONS", "NAME_ALIASES", "RigOptions", "hex_text"]

#: The fields each ``rig.*`` command takes (besides OSC's ``args`` list).
COMMAND_FIELDS = {"point": {"x", "y", "point"}, "switch": {"name", "rig"}, "neutral": set(), "hold": {"expression"},
                  "state": set(), "rigs": set(),
                  "expression.add": {"name", "expression", "position", "x", "y", "weights"},
                  "expression.move": {"name", "expression", "x", "y", "point", "position"},
                  "expression.remove": {"name", "expression"}, "hid_report": {"hex", "profile", "descriptor"}}

#: Commands whose ``name`` is their own (the rig, the expression): the same value may be given
#: under this key instead, so that ``name`` can pick the rig source (protocol/README).
NAME_ALIASES = {"switch": "rig", "expression.add": "expression", "expression.move": "expression",
                "expression.remove": "expression"}

DEFAULT_BUTTONS = {
    "r1": {"cmd": "rig.switch", "name": "next"},
    "l1": {"cmd": "rig.neutral"},
    "select": {"cmd": "calibrate"},
    "south": {"cmd": "rig.hold", "expression": "happy"},
}
_BUTTON_NAMES = set(POSITIONAL) | {a for p in PROFILES.values() for a in p.aliases.values()}


def _check_button(name: str) -> bool:
    return name in _BUTTON_NAMES or (name.startswith("b") and name[1:].isdigit() and int(name[1:]) > 0)


@dataclass(frozen=True)
class RigOptions:
    rig: str = opt("emotions", "rig name (faced/data/rigs or rig_dirs) or a path to a rig .toml file")
    rigs: list[str] = opt(["emotions", "chewing"], "the rigs that rig.switch next/prev cycles through")
    rig_dirs: list[str] = opt([], "extra directories searched (first) for rigs by name")
    method: Literal["grid", "exact"] = opt("grid", "natural-neighbour method: a precomputed grid (fast) or exact")
    resolution: int = opt(64, "grid nodes per side (the paper: 64)", min=8, max=512)
    point: list[float] = opt([], "start point [x, y]; empty: the rig's rest expression")
    gamepad: str = opt("auto", "auto (the first gamepad found), none, VID:PID (054c:09cc), "
                               "path:/dev/hidrawN or serial:TEXT")
    stick: Literal["left", "right"] = opt("left", "the stick that moves the point")
    dead_zone: float = opt(0.12, "radial dead zone (stick magnitude 0..1)", min=0.0, max=0.9)
    outer: float = opt(0.95, "stick magnitude that counts as full deflection", min=0.1, max=1.5)
    curve: float = opt(1.5, "response curve exponent (1 linear, 2 finer near the centre)", min=0.2, max=5.0)
    stick_mode: Literal["absolute", "latched"] = opt(
        "absolute", "absolute: the point follows the stick and springs back; "
                    "latched: the stick moves the point, which stays")
    speed: float = opt(1.5, "latched mode: rig units per second at full deflection", min=0.01, max=100.0)
    on_disconnect: Literal["hold", "neutral"] = opt(
        "hold", "when the pad is unplugged: hold the last point or return to the rest expression")
    poll_s: float = opt(1.0, "seconds between looks for a gamepad (hot-plug)", min=0.05, max=60.0)
    buttons: dict[str, dict[str, str]] = opt(
        DEFAULT_BUTTONS, "button -> action, e.g. r1 = { cmd = \"rig.switch\", name = \"next\" }")

    def __post_init__(self) -> None:
        from faced.devices.hid.hidapi_adapter import parse_selector

        try:
            parse_selector(self.gamepad)
        except ValueError as err:
            raise ConfigError("gamepad", self.gamepad, str(err)) from err
        if self.point and len(self.point) != 2:
            raise ConfigError("point", self.point, "[] or a list of 2 numbers [x, y]")
        if self.outer <= self.dead_zone:
            raise ConfigError("outer", self.outer, f"a number above dead_zone ({self.dead_zone})")
        for key, name in [("rig", self.rig)] + [(f"rigs[{i}]", n) for i, n in enumerate(self.rigs)]:
            try:
                check_rig(name, self.rig_dirs)   # parsed once per file version: no grid is built
            except ConfigError as err:
                # a missing rig: its own 'allowed'; a problem inside a rig file: with its path there
                raise ConfigError(key, name, err.allowed if err.path == "rig" else str(err)) from err
        for name, action in self.buttons.items():
            if not _check_button(name):
                raise ConfigError(f"buttons.{name}", action, "a button name: " + ", ".join(sorted(_BUTTON_NAMES))
                                  + ", or b1, b2, ... (generic pads)")
            if "cmd" not in action:
                raise ConfigError(f"buttons.{name}", action,
                                  "a table with 'cmd' (e.g. { cmd = \"rig.switch\", name = \"next\" })")
            cmd = str(action["cmd"])
            if cmd.startswith("rig.") and cmd[4:] not in COMMAND_FIELDS:
                raise ConfigError(f"buttons.{name}.cmd", cmd, "a rig command: " + ", ".join(
                    f"rig.{c}" for c in COMMAND_FIELDS) + ", or another control command (faced ctl help)")
            extra = sorted(set(action) - {"cmd"} - COMMAND_FIELDS.get(cmd[4:], set(action)))
            if cmd.startswith("rig.") and extra:
                raise ConfigError(f"buttons.{name}.{extra[0]}", action[extra[0]], f"a field of {cmd}: "
                                  + (", ".join(sorted(COMMAND_FIELDS[cmd[4:]])) or "none"))


def hex_text(value: Any, field: str) -> str:
    """A hex field's text; an integer is its digits (``faced ctl send rig.hid_report hex=10``
    sends the JSON number 10, and JSON writes integers without leading zeros: the digits typed)."""
    if isinstance(value, int) and not isinstance(value, bool) and value >= 0:
        return str(value)
    if not isinstance(value, str):
        raise ControlError(f"rig.hid_report: {field} = {value!r}; allowed: the bytes in hex, as text "
                           "('01 80 80 ...')")
    return value
