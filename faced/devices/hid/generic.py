"""The generic, descriptor-driven decoder: any class-compliant pad, its axes, hat and
buttons found in its HID report descriptor.

Pure module: standard library only.
"""

from __future__ import annotations

from dataclasses import dataclass

from faced.devices.hid.decoder import Decoder, ReportError
from faced.devices.hid.descriptor import DescriptorError, Field, ReportDescriptor, extract
from faced.devices.hid.state import GamepadState, with_aliases

__all__ = ["GenericDecoder"]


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
