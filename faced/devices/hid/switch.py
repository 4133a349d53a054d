"""Nintendo Switch Pro controller: its init sequence, the factory stick calibration
from SPI flash, and the 0x30/0x21/0x3F input reports; layouts in
:mod:`faced.devices.hid.profiles`.

Pure module: standard library only.
"""

from __future__ import annotations

from faced.devices.hid.decoder import Decoder, ReportError, _check_len
from faced.devices.hid.state import GamepadState, with_aliases

__all__ = ["SWITCH_CENTRE", "SWITCH_REACH", "SWITCH_SPI_STICK_CAL", "SwitchPro", "parse_switch_stick_calibration",
           "switch_init_reports"]


#: Nominal 12-bit stick centre and reach of a Switch Pro controller, used until (or when
#: not) the factory calibration has been read from the pad's SPI flash.
SWITCH_CENTRE, SWITCH_REACH = 2048.0, 1600.0
#: SPI flash range of the factory stick calibration (left stick 9 bytes, right stick 9).
SWITCH_SPI_STICK_CAL = (0x603D, 18)

#: Per axis (lx, ly, rx, ry): (centre, reach below, reach above).
AxisCal = tuple[float, float, float]
_NOMINAL: tuple[AxisCal, ...] = ((SWITCH_CENTRE, SWITCH_REACH, SWITCH_REACH),) * 4


def _norm_cal(v: int, cal: AxisCal) -> float:
    centre, below, above = cal
    d = v - centre
    return max(-1.0, min(1.0, d / above if d >= 0 else d / below))


def _unpack12(b: bytes) -> tuple[int, int]:
    return b[0] | ((b[1] & 0x0F) << 8), (b[1] >> 4) | (b[2] << 4)


def parse_switch_stick_calibration(data: bytes) -> tuple[AxisCal, ...]:
    """The factory stick calibration (18 bytes read from SPI 0x603D) as (centre, reach
    below, reach above) for lx, ly, rx, ry.  Left stick: X/Y max above centre, X/Y
    centre, X/Y min below centre; right stick: centre, min below, max above (SDL's
    SDL_hidapi_switch.c documents the order).  Unprogrammed values (0xFFF) or a reach
    of 0 fall back to the nominal values for that axis."""
    if len(data) < 18:
        raise ReportError("short", f"Switch Pro stick calibration: {len(data)} bytes, needs 18")
    lmax = _unpack12(data[0:3])
    lcen = _unpack12(data[3:6])
    lmin = _unpack12(data[6:9])
    rcen = _unpack12(data[9:12])
    rmin = _unpack12(data[12:15])
    rmax = _unpack12(data[15:18])
    out = []
    for centre, below, above in ((lcen[0], lmin[0], lmax[0]), (lcen[1], lmin[1], lmax[1]),
                                 (rcen[0], rmin[0], rmax[0]), (rcen[1], rmin[1], rmax[1])):
        if 0xFFF in (centre, below, above) or below == 0 or above == 0:
            out.append(_NOMINAL[0])
        else:
            out.append((float(centre), float(below), float(above)))
    return tuple(out)


class SwitchPro(Decoder):
    profile = "switch-pro"
    label = "Switch Pro Controller"
    aliases = {"south": "b", "east": "a", "west": "y", "north": "x", "l1": "l", "r1": "r",
               "l2": "zl", "r2": "zr", "select": "minus", "start": "plus"}

    def __init__(self, calibration: tuple[AxisCal, ...] = _NOMINAL) -> None:
        self.calibration = calibration

    def take_reply(self, r: bytes) -> bool:
        """Use a subcommand reply (0x21) to the factory-calibration SPI read, if it is one."""
        addr, length = SWITCH_SPI_STICK_CAL
        if len(r) >= 20 + length and r[0] == 0x21 and r[13] & 0x80 and r[14] == 0x10 \
                and int.from_bytes(r[15:19], "little") == addr and r[19] == length:
            self.calibration = parse_switch_stick_calibration(r[20:20 + length])
            return True
        return False

    def _decode(self, r: bytes) -> GamepadState | None:
        rid = r[0]
        if rid in (0x30, 0x21):
            _check_len(r, 12, self.label)
            right, shared, left = r[3], r[4], r[5]
            pressed: set[str] = set()
            for byte, table in ((right, ((0x01, "west"), (0x02, "north"), (0x04, "south"), (0x08, "east"),
                                         (0x40, "r1"), (0x80, "r2"))),
                                (shared, ((0x01, "select"), (0x02, "start"), (0x04, "r3"), (0x08, "l3"),
                                          (0x10, "home"), (0x20, "capture"))),
                                (left, ((0x40, "l1"), (0x80, "l2")))):
                pressed.update(name for bit, name in table if byte & bit)
            up, down, lft, rgt = bool(left & 0x02), bool(left & 0x01), bool(left & 0x08), bool(left & 0x04)
            hat = _hat_from_dpad(up, down, lft, rgt)
            lx, ly = _unpack12(r[6:9])
            rx, ry = _unpack12(r[9:12])
            c = self.calibration
            return GamepadState(_norm_cal(lx, c[0]), _norm_cal(ly, c[1]), _norm_cal(rx, c[2]), _norm_cal(ry, c[3]),
                                float("l2" in pressed), float("r2" in pressed), hat,
                                with_aliases(pressed, self.aliases, hat))
        if rid == 0x3F:
            _check_len(r, 12, self.label)
            b1, b2, h = r[1], r[2], r[3]
            pressed = {n for bit, n in ((0x01, "south"), (0x02, "east"), (0x04, "west"), (0x08, "north"),
                                        (0x10, "l1"), (0x20, "r1"), (0x40, "l2"), (0x80, "r2")) if b1 & bit}
            pressed |= {n for bit, n in ((0x01, "select"), (0x02, "start"), (0x04, "l3"), (0x08, "r3"),
                                         (0x10, "home"), (0x20, "capture")) if b2 & bit}
            hat = h if h < 8 else -1
            axes = [int.from_bytes(r[4 + 2 * k:6 + 2 * k], "little") for k in range(4)]
            n = [max(-1.0, min(1.0, (a - 32768) / 32768)) for a in axes]
            return GamepadState(n[0], -n[1], n[2], -n[3], float("l2" in pressed), float("r2" in pressed),
                                hat, with_aliases(pressed, self.aliases, hat))
        if rid == 0x81:
            return None  # acknowledgement of a USB command
        raise self._unknown(r)


def _hat_from_dpad(up: bool, down: bool, left: bool, right: bool) -> int:
    if up and right:
        return 1
    if down and right:
        return 3
    if down and left:
        return 5
    if up and left:
        return 7
    return 0 if up else 2 if right else 4 if down else 6 if left else -1


#: Neutral rumble data (both motors off) in a Switch output report.
_SWITCH_RUMBLE_OFF = bytes([0x00, 0x01, 0x40, 0x40, 0x00, 0x01, 0x40, 0x40])


def switch_init_reports(bluetooth: bool) -> list[bytes]:
    """Output reports that make a Switch Pro controller send full 0x30 reports.

    USB: handshake (0x80 0x02), high speed (0x80 0x03), handshake again, then the
    subcommands "SPI flash read" of the factory stick calibration (0x10, address 0x603D,
    18 bytes; the reply goes to :meth:`SwitchPro.take_reply`), "enable vibration" (0x48
    0x01) and "set input report mode 0x30" (0x03 0x30), then "HID only, no USB timeout"
    (0x80 0x04).  Bluetooth: the subcommands only.  Each report is padded to 64 bytes
    (USB) or 49 (Bluetooth).
    """
    size = 49 if bluetooth else 64

    def pad(b: bytes) -> bytes:
        return b + bytes(size - len(b))

    def sub(counter: int, cmd: int, arg: bytes) -> bytes:
        return pad(bytes([0x01, counter & 0x0F]) + _SWITCH_RUMBLE_OFF + bytes([cmd]) + arg)

    addr, length = SWITCH_SPI_STICK_CAL
    out = [] if bluetooth else [pad(b"\x80\x02"), pad(b"\x80\x03"), pad(b"\x80\x02")]
    out += [sub(0, 0x10, addr.to_bytes(4, "little") + bytes([length])),   # read the stick calibration
            sub(1, 0x48, b"\x01"), sub(2, 0x03, b"\x30")]
    if not bluetooth:
        out.append(pad(b"\x80\x04"))
    return out
