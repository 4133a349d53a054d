"""Xbox Wireless controllers over Bluetooth: report 0x01 (sticks, triggers, hat,
buttons, in the two firmware layouts) and 0x02 (the guide button); layouts in
:mod:`faced.devices.hid.profiles`.

Pure module: standard library only.
"""

from __future__ import annotations

from faced.devices.hid.decoder import Decoder, _check_len
from faced.devices.hid.state import GamepadState, with_aliases

__all__ = ["XboxWireless"]


class XboxWireless(Decoder):
    profile = "xbox-bt"
    label = "Xbox Wireless Controller (Bluetooth)"
    aliases = {"south": "a", "east": "b", "west": "x", "north": "y", "l1": "lb", "r1": "rb",
               "l2": "lt", "r2": "rt", "select": "view", "start": "menu", "home": "guide", "capture": "share"}
    #: Pads whose byte 16 bit 0 is a Share button (Xbox Series X|S); on others it is View.
    SHARE_PIDS = {0x0B13}

    def __init__(self, product_id: int | None = None) -> None:
        self._guide = False
        self._last: GamepadState | None = None
        self._share = product_id is None or product_id in self.SHARE_PIDS

    def _decode(self, r: bytes) -> GamepadState | None:
        rid = r[0]
        if rid == 0x01:
            _check_len(r, 16, self.label)
            ax = [int.from_bytes(r[1 + 2 * k:3 + 2 * k], "little") for k in range(4)]
            n = [max(-1.0, min(1.0, (a - 32767.5) / 32767.5)) for a in ax]
            lt = min(int.from_bytes(r[9:11], "little"), 1023) / 1023.0
            rt = min(int.from_bytes(r[11:13], "little"), 1023) / 1023.0
            h = r[13]
            hat = h - 1 if 1 <= h <= 8 else -1
            if len(r) == 16:
                # Xbox One S, firmware 3.1: a 16-byte report; guide comes in report 0x02
                pressed = {name for bit, name in ((0x01, "south"), (0x02, "east"), (0x04, "west"), (0x08, "north"),
                                                  (0x10, "l1"), (0x20, "r1"), (0x40, "select"), (0x80, "start"))
                           if r[14] & bit}
                pressed |= {name for bit, name in ((0x01, "l3"), (0x02, "r3")) if r[15] & bit}
            else:
                pressed = {name for bit, name in ((0x01, "south"), (0x02, "east"), (0x08, "west"), (0x10, "north"),
                                                  (0x40, "l1"), (0x80, "r1")) if r[14] & bit}
                pressed |= {name for bit, name in ((0x04, "select"), (0x08, "start"), (0x10, "home"),
                                                   (0x20, "l3"), (0x40, "r3")) if r[15] & bit}
                if r[16] & 0x01:
                    pressed.add("capture" if self._share else "select")
            if lt > 0.5:
                pressed.add("l2")
            if rt > 0.5:
                pressed.add("r2")
            if self._guide:
                pressed.add("home")
            self._last = GamepadState(n[0], -n[1], n[2], -n[3], lt, rt, hat, with_aliases(pressed, self.aliases, hat))
            return self._last
        if rid == 0x02:
            _check_len(r, 2, self.label)
            self._guide = bool(r[1] & 0x01)
            if self._last is None:
                return None
            b = set(self._last.buttons) - {"home", "guide"}
            if self._guide:
                b |= {"home", "guide"}
            self._last = GamepadState(self._last.lx, self._last.ly, self._last.rx, self._last.ry,
                                      self._last.lt, self._last.rt, self._last.hat, frozenset(b))
            return self._last
        raise self._unknown(r)
