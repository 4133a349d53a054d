"""Gamepads over HID: a generic report-descriptor parser, profiles for pads that need
more, a pure report -> :class:`GamepadState` decode, and the hidapi adapter.

Consumes: HID report descriptors and input reports (bytes); through the adapter, the
game controllers hidapi enumerates.  Emits: :class:`GamepadState` (sticks, triggers,
hat, named buttons).  hidapi is imported only in ``hidapi_adapter`` and only when a pad
is looked for, so this package imports without it.
"""

from faced.devices.hid.descriptor import DescriptorError, Field, ReportDescriptor, extract, parse_descriptor
from faced.devices.hid.hidapi_adapter import HidGamepadReader, enumerate_gamepads, list_gamepads, parse_selector
from faced.devices.hid.linux import UDEV_RULE, permission_message, xbox_usb_devices
from faced.devices.hid.profiles import (PROFILES, Decoder, ReportError, make_decoder, match_profile,
                                        profile_names, switch_init_reports)
from faced.devices.hid.state import GamepadState

__all__ = ["DescriptorError", "Field", "ReportDescriptor", "extract", "parse_descriptor",
           "HidGamepadReader", "enumerate_gamepads", "list_gamepads", "parse_selector",
           "UDEV_RULE", "permission_message", "xbox_usb_devices",
           "PROFILES", "Decoder", "ReportError", "make_decoder", "match_profile", "profile_names",
           "switch_init_reports", "GamepadState"]
