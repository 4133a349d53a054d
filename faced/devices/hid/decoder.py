"""The decoder interface of gamepad profiles: one device's input reports (bytes,
report ID first) in, :class:`GamepadState` (or None for a report without input state)
out; bad reports raise :class:`ReportError` with a ``reason`` the caller counts
(``short``, ``unknown_id``, ``bad_crc``).

Pure module: standard library only.
"""

from __future__ import annotations

from faced.devices.hid.state import GamepadState
from faced.errors import ProtocolError

__all__ = ["MICROSOFT", "NINTENDO", "SONY", "Decoder", "ReportError"]


SONY, NINTENDO, MICROSOFT = 0x054C, 0x057E, 0x045E


class ReportError(ProtocolError):
    """An input report that is too short, has an unknown report ID, or fails its CRC."""

    def __init__(self, reason: str, message: str) -> None:
        self.reason = reason
        super().__init__(message)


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
