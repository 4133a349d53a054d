"""Gamepad profiles: choosing the input-report decoder for a pad.  The decoders live
per pad family (:mod:`.sony`, :mod:`.switch`, :mod:`.xbox`; the descriptor-driven one
in :mod:`.generic`) and are re-exported here.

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
  Share on Series X|S pads, View on older firmware.  Report 0x02 is the guide button.
  Xbox pads on USB are not HID on Linux (xpad driver): see faced.devices.hid.xbox_usb_notice.

Pure module: standard library only.
"""

from __future__ import annotations

from faced.devices.hid.decoder import MICROSOFT, NINTENDO, SONY, Decoder, ReportError
from faced.devices.hid.descriptor import DescriptorError, parse_descriptor
from faced.devices.hid.generic import GenericDecoder
from faced.devices.hid.sony import DualSense, DualShock4, ps_bt_crc
from faced.devices.hid.switch import SwitchPro, parse_switch_stick_calibration, switch_init_reports
from faced.devices.hid.xbox import XboxWireless

__all__ = ["PROFILES", "Decoder", "DualSense", "DualShock4", "GenericDecoder", "ReportError", "SwitchPro",
           "XboxWireless", "make_decoder", "match_profile", "parse_switch_stick_calibration", "profile_names",
           "ps_bt_crc", "switch_init_reports"]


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
