"""PlayStation pads: DualShock 4 and DualSense input reports (USB and Bluetooth,
with the Bluetooth CRC); layouts in :mod:`faced.devices.hid.profiles`.

Pure module: standard library only.
"""

from __future__ import annotations

import zlib

from faced.devices.hid.decoder import Decoder, ReportError, _check_len, _u8
from faced.devices.hid.state import GamepadState, with_aliases

__all__ = ["DualSense", "DualShock4", "ps_bt_crc"]


def ps_bt_crc(data: bytes) -> int:
    """CRC-32 of a PlayStation Bluetooth input report: seed byte 0xA1, then ``data``."""
    return zlib.crc32(data, zlib.crc32(b"\xa1")) & 0xFFFFFFFF


_SONY_ALIASES = {"south": "cross", "east": "circle", "west": "square", "north": "triangle",
                 "home": "ps"}


def _sony_common(p: bytes, b0: int, b1: int, b2: int, l2: int, r2: int, aliases: dict[str, str],
                 select: str) -> GamepadState:
    hat = b0 & 0x0F
    hat = hat if hat < 8 else -1
    pressed = set()
    for bit, name in ((0x10, "west"), (0x20, "south"), (0x40, "east"), (0x80, "north")):
        if b0 & bit:
            pressed.add(name)
    for bit, name in ((0x01, "l1"), (0x02, "r1"), (0x04, "l2"), (0x08, "r2"), (0x10, "select"),
                      (0x20, "start"), (0x40, "l3"), (0x80, "r3")):
        if b1 & bit:
            pressed.add(name)
    for bit, name in ((0x01, "home"), (0x02, "touchpad"), (0x04, "mute")):
        if b2 & bit:
            pressed.add(name)
    al = dict(aliases)
    al["select"] = select
    al["start"] = "options"
    return GamepadState(_u8(p[0]), -_u8(p[1]), _u8(p[2]), -_u8(p[3]), l2 / 255.0, r2 / 255.0, hat,
                        with_aliases(pressed, al, hat))


def _check_bt(r: bytes, label: str) -> None:
    """A 78-byte Sony Bluetooth input report whose last four bytes are its CRC-32."""
    _check_len(r, 78, label)
    if ps_bt_crc(r[:74]) != int.from_bytes(r[74:78], "little"):
        raise ReportError("bad_crc", f"{label}: Bluetooth report 0x{r[0]:02x} fails its CRC-32")


class DualShock4(Decoder):
    profile = "dualshock4"
    label = "DualShock 4"
    aliases = _SONY_ALIASES

    def _decode(self, r: bytes) -> GamepadState | None:
        rid = r[0]
        if rid == 0x01:
            _check_len(r, 10, self.label)  # Bluetooth short report: 10 bytes; USB: 64
            if len(r) >= 64 and r[31] & 0x04:
                return None  # USB dongle with no controller paired
            p = r[1:]
            return _sony_common(p, p[4], p[5], p[6], p[7], p[8], self.aliases, "share")
        if 0x11 <= rid <= 0x19:
            _check_bt(r, self.label)
            if not r[1] & 0x80:
                return None  # no input data in this report
            p = r[3:]
            return _sony_common(p, p[4], p[5], p[6], p[7], p[8], self.aliases, "share")
        raise self._unknown(r)


class DualSense(Decoder):
    profile = "dualsense"
    label = "DualSense"
    aliases = _SONY_ALIASES

    def _decode(self, r: bytes) -> GamepadState | None:
        rid = r[0]
        if rid == 0x01:
            if len(r) < 64:  # Bluetooth before the full mode: the DualShock 4 short layout
                _check_len(r, 10, self.label)
                p = r[1:]
                return _sony_common(p, p[4], p[5], p[6], p[7], p[8], self.aliases, "create")
            p = r[1:]
        elif rid == 0x31:
            _check_bt(r, self.label)
            p = r[2:]
        else:
            raise self._unknown(r)
        return _sony_common(p, p[7], p[8], p[9], p[4], p[5], self.aliases, "create")
