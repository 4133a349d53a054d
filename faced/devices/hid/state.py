"""The decoded state of a gamepad, the same for every pad and profile.

Sticks are normalised to [-1, 1] with +x right and +y up (HID reports usually have +y
down: decoders flip it).  Triggers are in [0, 1].  The hat is -1 (centred) or 0..7
clockwise from north.  ``buttons`` holds the names of the pressed buttons: the
positional names every profile uses (south, east, west, north, l1, r1, l2, r2, select,
start, l3, r3, home, touchpad, capture, dpad_up/down/left/right) plus the pad's own
labels (cross, circle, a, b, ...) so a config can use either; generic pads name their
buttons b1, b2, ...
"""

from __future__ import annotations

from dataclasses import dataclass, field

__all__ = ["GamepadState", "HAT_DPAD", "with_aliases", "POSITIONAL"]

POSITIONAL = ("south", "east", "west", "north", "l1", "r1", "l2", "r2", "select", "start",
              "l3", "r3", "home", "touchpad", "capture", "mute",
              "dpad_up", "dpad_down", "dpad_left", "dpad_right")

#: Hat direction (0 = north, clockwise) -> the d-pad buttons it presses.
HAT_DPAD: dict[int, tuple[str, ...]] = {
    0: ("dpad_up",), 1: ("dpad_up", "dpad_right"), 2: ("dpad_right",), 3: ("dpad_down", "dpad_right"),
    4: ("dpad_down",), 5: ("dpad_down", "dpad_left"), 6: ("dpad_left",), 7: ("dpad_up", "dpad_left"),
}


def with_aliases(pressed: set[str], aliases: dict[str, str], hat: int) -> frozenset[str]:
    """Add the pad's own labels (``aliases``: positional -> label) and the d-pad from the hat."""
    out = set(pressed)
    out.update(aliases[p] for p in pressed if p in aliases)
    out.update(HAT_DPAD.get(hat, ()))
    return frozenset(out)


@dataclass(frozen=True)
class GamepadState:
    """One decoded input report."""

    lx: float = 0.0
    ly: float = 0.0
    rx: float = 0.0
    ry: float = 0.0
    lt: float = 0.0
    rt: float = 0.0
    hat: int = -1
    buttons: frozenset[str] = field(default_factory=frozenset)

    def stick(self, which: str) -> tuple[float, float]:
        """``"left"`` or ``"right"`` stick as ``(x, y)``."""
        return (self.lx, self.ly) if which == "left" else (self.rx, self.ry)

    def as_dict(self) -> dict:
        return {"lx": round(self.lx, 4), "ly": round(self.ly, 4), "rx": round(self.rx, 4),
                "ry": round(self.ry, 4), "lt": round(self.lt, 4), "rt": round(self.rt, 4),
                "hat": self.hat, "buttons": sorted(self.buttons)}
