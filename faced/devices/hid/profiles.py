"""Gamepad profiles: input-report decoders for pads whose reports need more than the
generic descriptor parser, and the generic decoder itself.

Consumes: raw input reports (bytes, report ID first, as hidapi's ``read`` returns them).
Emits: :class:`GamepadState`, or None for a valid report that carries no input state
(an acknowledgement, a dongle without a pad).  Bad reports raise :class:`ReportError`
with a ``reason`` the caller counts: ``short``, ``unknown_id``, ``bad_crc``.

Layouts (facts from the public sources in REFERENCES.md 9: SDL's
src/joystick/hidapi/SDL_hidapi_ps4.c, _ps5.c, _switch.c, _xboxone.c and Linux's
drivers/hid/hid-playstation.c):

* DualShock 4 (054c:05c4, 054c:09cc, dongle 054c:0ba0).  USB report 0x01, 64 bytes;
  Bluetooth starts with the short report 0x01 (10 bytes, same first 9 payload bytes) and,
  once feature report 0x02 has been read, sends 0x11 (78 bytes: 2 more header bytes,
  byte 1 bit 7 = input present, CRC-32 of 0xA1 + bytes 0..73 in bytes 74..77, LE).
  Payload: LX LY RX RY (0x80 centre, +y down), buttons (hat low nibble; square 0x10,
  cross 0x20, circle 0x40, triangle 0x80), (L1 R1 L2 R2 share options L3 R3),
  (PS 0x01, touchpad 0x02), L2 analog, R2 analog.
* DualSense (054c:0ce6, Edge 054c:0df2).  USB report 0x01, 64 bytes; Bluetooth 0x31,
  78 bytes, one more header byte, CRC as above; before feature report 0x05 is read,
  Bluetooth sends the short 0x01 report of the DualShock 4 layout.  Payload: LX LY RX RY
  L2 R2 seq, buttons0 (hat, square cross circle triangle), buttons1 (L1 R1 L2 R2 create
  options L3 R3), buttons2 (PS 0x01, touchpad 0x02, mute 0x04).
* Switch Pro (057e:2009).  Needs an init sequence before it sends full reports (0x30):
  see :func:`switch_init_reports`.  0x30 and 0x21 (subcommand reply) carry: timer,
  battery, right buttons (Y X B A SR SL R ZR), shared (- + RS LS home capture), left
  buttons (down up right left SR SL L ZL), left and right sticks as two packed 12-bit
  values each (+y up), scaled by the factory calibration read from SPI flash at open
  (nominal centre 2048 and reach 1600 until then).  0x3F is the simple Bluetooth
  report; 0x81 an acknowledgement.
* Xbox Wireless over Bluetooth (045e:02e0, 02fd, 0b05, 0b13, 0b20, 0b22).  Report 0x01:
  four u16 LE sticks (0x8000 centre, +y down), two 10-bit triggers, hat 1..8 (0 centred),
  then buttons.  16 bytes (One S firmware 3.1): (A B X Y LB RB view menu), (LS RS).
  17 bytes or more: (A B - X Y - LB RB), (- - view menu guide LS RS), then byte 16 bit 0:
  Share on Series X|S pads, View on older firmware.  Report 0x02 is the guide button.  Xbox pads on USB are not HID on Linux (xpad driver): see
  faced.devices.hid.xbox_usb_notice.

Pure module: standard library only.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass

from faced.devices.hid.descriptor import DescriptorError, Field, ReportDescriptor, extract, parse_descriptor
from faced.devices.hid.state import GamepadState, with_aliases
from faced.errors import ProtocolError

__all__ = ["ReportError", "Decoder", "PROFILES", "match_profile", "make_decoder", "profile_names",
           "switch_init_reports", "parse_switch_stick_calibration", "ps_bt_crc"]

SONY, NINTENDO, MICROSOFT = 0x054C, 0x057E, 0x045E


class ReportError(ProtocolError):
    """An input report that is too short, has an unknown report ID, or fails its CRC."""

    def __init__(self, reason: str, message: str) -> None:
        self.reason = reason
        super().__init__(message)


def ps_bt_crc(data: bytes) -> int:
    """CRC-32 of a PlayStation Bluetooth input report: seed byte 0xA1, then ``data``."""
    return zlib.crc32(data, zlib.crc32(b"\xa1")) & 0xFFFFFFFF


def _u8(v: int) -> float:
    return max(-1.0, min(1.0, (v - 127.5) / 127.5))


def _check_len(report: bytes, need: int, what: str) -> None:
    if len(report) < need:
        raise ReportError("short", f"{what}: report 0x{report[0]:02x} has {len(report)} bytes, needs {need}")


class Decoder:
    """Turns one device's input reports into :class:`GamepadState` (may keep state)."""

    profile = "?"
    label = "?"
    #: positional name -> the pad's own label, added to ``GamepadState.buttons``
    aliases: dict[str, str] = {}

    def decode(self, report: bytes) -> GamepadState | None:
        if not report:
            raise ReportError("short", f"{self.label}: empty report")
        return self._decode(bytes(report))

    def _decode(self, report: bytes) -> GamepadState | None:
        raise NotImplementedError

    def _unknown(self, report: bytes) -> ReportError:
        return ReportError("unknown_id", f"{self.label}: unknown input report ID 0x{report[0]:02x} "
                                         f"({len(report)} bytes)")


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
            _check_len(r, 78, self.label)
            if ps_bt_crc(r[:74]) != int.from_bytes(r[74:78], "little"):
                raise ReportError("bad_crc", f"{self.label}: Bluetooth report 0x{rid:02x} fails its CRC-32")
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
            _check_len(r, 78, self.label)
            if ps_bt_crc(r[:74]) != int.from_bytes(r[74:78], "little"):
                raise ReportError("bad_crc", f"{self.label}: Bluetooth report 0x31 fails its CRC-32")
            p = r[2:]
        else:
            raise self._unknown(r)
        return _sony_common(p, p[7], p[8], p[9], p[4], p[5], self.aliases, "create")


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
            pressed = set()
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


# ---- the generic, descriptor-driven decoder --------------------------------------------

GD, BUTTON_PAGE, SIM = 0x01, 0x09, 0x02
X, Y, Z, RX, RY, RZ, HAT = 0x30, 0x31, 0x32, 0x33, 0x34, 0x35, 0x39
GAMEPAD_USAGES = {(GD, 0x04), (GD, 0x05), (GD, 0x08)}


@dataclass(frozen=True)
class _Slot:
    field: Field
    index: int

    def read(self, report: bytes, ids: bool) -> int:
        return extract(report, self.field, ids, self.index)

    def norm(self, report: bytes, ids: bool) -> float:
        f = self.field
        span = f.logical_max - f.logical_min
        if span <= 0:
            return 0.0
        return max(-1.0, min(1.0, 2.0 * (self.read(report, ids) - f.logical_min) / span - 1.0))


class GenericDecoder(Decoder):
    """Any class-compliant pad: axes, hat and buttons found in its report descriptor.

    Left stick = X, Y.  Right stick = Z, Rz when both exist (the usual DirectInput
    layout), else Rx, Ry; the other pair, or Simulation Brake/Accelerator, are the
    triggers.  Buttons are named b1, b2, ... after their HID usage numbers.
    """

    profile = "generic"

    def __init__(self, desc: ReportDescriptor, device: str = "device") -> None:
        self.label = device
        self.ids = desc.uses_report_ids
        axes: dict[int, _Slot] = {}
        sim: dict[int, _Slot] = {}
        hat: _Slot | None = None
        buttons: list[tuple[_Slot, int]] = []
        arrays: list[Field] = []
        in_pad = [f for f in desc.inputs() if f.application in GAMEPAD_USAGES]
        if not in_pad:
            apps = ", ".join(f"0x{p:02x}/0x{u:02x}" for p, u in desc.applications) or "none"
            raise DescriptorError(f"{device}: the report descriptor has no joystick or gamepad collection "
                                  f"(usage page 0x01, usage 0x04/0x05; found application collections: {apps})")
        for f in in_pad:
            if f.is_constant:
                continue
            if not f.is_variable:
                if any(p == BUTTON_PAGE for p, _ in f.usages):
                    arrays.append(f)
                continue
            for k in range(f.count):
                usage = f.usage_at(k)
                if usage is None:
                    continue
                page, u = usage
                if page == GD and X <= u <= RZ:
                    axes.setdefault(u, _Slot(f, k))
                elif page == GD and u == HAT and hat is None:
                    hat = _Slot(f, k)
                elif page == SIM and u in (0xC4, 0xC5):
                    sim.setdefault(u, _Slot(f, k))
                elif page == BUTTON_PAGE and u > 0:
                    buttons.append((_Slot(f, k), u))
        if X not in axes or Y not in axes:
            raise DescriptorError(f"{device}: the report descriptor's gamepad collection has no X and Y axes "
                                  f"(found axes: {', '.join(hex(u) for u in sorted(axes)) or 'none'})")
        self.axes, self.sim, self.hat, self.buttons, self.arrays = axes, sim, hat, buttons, arrays
        if Z in axes and RZ in axes:
            self.right, self.triggers = (Z, RZ), (RX, RY)
        else:
            self.right, self.triggers = (RX, RY), (Z, RZ)
        self.report_ids = {s.field.report_id for s in list(axes.values()) + [b for b, _ in buttons]}
        self.min_len = {rid: desc.report_bytes(rid) for rid in self.report_ids}

    def _decode(self, r: bytes) -> GamepadState | None:
        rid = r[0] if self.ids else 0
        if rid not in self.report_ids:
            if self.ids:
                raise self._unknown(r)
        need = self.min_len.get(rid, 0)
        if len(r) < need:
            raise ReportError("short", f"{self.label}: report 0x{rid:02x} has {len(r)} bytes, needs {need}")

        def axis(u: int, default: float = 0.0) -> float:
            s = self.axes.get(u)
            return s.norm(r, self.ids) if s is not None and s.field.report_id == rid else default

        def trigger(u: int, sim_u: int) -> float:
            s = self.sim.get(sim_u)
            if s is not None and s.field.report_id == rid:
                return (s.norm(r, self.ids) + 1.0) / 2.0
            s = self.axes.get(u)
            return (s.norm(r, self.ids) + 1.0) / 2.0 if s is not None and s.field.report_id == rid else 0.0

        hat = -1
        if self.hat is not None and self.hat.field.report_id == rid:
            f = self.hat.field
            v = self.hat.read(r, self.ids) - f.logical_min
            span = f.logical_max - f.logical_min
            if 0 <= v <= span:
                hat = v if span == 7 else (v * 2 if span == 3 else -1)
        pressed = {f"b{u}" for s, u in self.buttons if s.field.report_id == rid and s.read(r, self.ids)}
        for f in self.arrays:
            if f.report_id != rid:
                continue
            for k in range(f.count):
                v = extract(r, f, self.ids, k) - f.logical_min
                if 0 <= v < len(f.usages) and f.usages[v][0] == BUTTON_PAGE and f.usages[v][1] > 0:
                    pressed.add(f"b{f.usages[v][1]}")
        return GamepadState(axis(X), -axis(Y), axis(self.right[0]), -axis(self.right[1]),
                            trigger(self.triggers[0], 0xC5), trigger(self.triggers[1], 0xC4), hat,
                            with_aliases(pressed, {}, hat))


# ---- selection -------------------------------------------------------------------------

PROFILES: dict[str, type[Decoder]] = {
    "dualshock4": DualShock4, "dualsense": DualSense, "switch-pro": SwitchPro, "xbox-bt": XboxWireless,
}

_IDS: dict[tuple[int, int], str] = {
    (SONY, 0x05C4): "dualshock4", (SONY, 0x09CC): "dualshock4", (SONY, 0x0BA0): "dualshock4",
    (SONY, 0x0CE6): "dualsense", (SONY, 0x0DF2): "dualsense",
    (NINTENDO, 0x2009): "switch-pro",
    (MICROSOFT, 0x02E0): "xbox-bt", (MICROSOFT, 0x02FD): "xbox-bt", (MICROSOFT, 0x0B05): "xbox-bt",
    (MICROSOFT, 0x0B13): "xbox-bt", (MICROSOFT, 0x0B20): "xbox-bt", (MICROSOFT, 0x0B22): "xbox-bt",
}


def profile_names() -> list[str]:
    return sorted(PROFILES) + ["generic"]


def match_profile(vendor_id: int, product_id: int) -> str | None:
    """The profile for a vendor/product pair, or None (the generic decoder then applies)."""
    return _IDS.get((vendor_id, product_id))


def make_decoder(profile: str | None, descriptor: bytes | None = None, device: str = "device",
                 product_id: int | None = None) -> Decoder:
    """A decoder for ``profile``; ``None`` or ``"generic"`` parses ``descriptor``."""
    if profile == "xbox-bt":
        return XboxWireless(product_id)
    if profile in PROFILES:
        return PROFILES[profile]()
    if profile not in (None, "generic"):
        raise ValueError(f"unknown gamepad profile {profile!r}; profiles: {', '.join(profile_names())}")
    if descriptor is None:
        raise DescriptorError(f"{device}: no profile matches and no report descriptor was given")
    return GenericDecoder(parse_descriptor(descriptor, device), device)
