"""A generic HID report-descriptor parser (HID 1.11, section 6.2.2) and field extraction.

Consumes: the raw report descriptor bytes a device returns (hidapi
``get_report_descriptor``).  Emits: a :class:`ReportDescriptor` listing every input,
output and feature field with its usage page, usages, report ID, bit offset, bit size,
count and logical range, plus the application collections; and
:func:`extract` to read a field's values out of a report.

Only what the descriptor says is used: short items (main, global, local), long items
are skipped, Push/Pop are honoured, extended (32-bit) usages carry their own page.
Logical minimum and maximum are signed as the spec says; a maximum that only makes sense
unsigned (``Logical Maximum (255)`` written in one byte) is read unsigned.

Pure module: standard library only.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Literal

from faced.errors import DeviceError

__all__ = ["DescriptorError", "Field", "ReportDescriptor", "parse_descriptor", "extract"]

Kind = Literal["input", "output", "feature"]

# Main item tags
_INPUT, _OUTPUT, _FEATURE, _COLLECTION, _END_COLLECTION = 0x8, 0x9, 0xB, 0xA, 0xC
_MAIN_KIND: dict[int, Kind] = {_INPUT: "input", _OUTPUT: "output", _FEATURE: "feature"}

#: The largest report accepted (hidraw reports are at most 16 KiB; real pads use < 1 KiB).
_MAX_REPORT_BITS = 8 * 16384

# Input/Output/Feature flag bits
CONSTANT, VARIABLE, RELATIVE, NULL_STATE = 0x01, 0x02, 0x04, 0x40


class DescriptorError(DeviceError):
    """A report descriptor cannot be parsed, or describes no usable gamepad."""


@dataclass(frozen=True)
class Field:
    """One main item: ``count`` values of ``bit_size`` bits starting at ``bit_offset``.

    ``bit_offset`` counts from the first byte after the report ID (byte 0 of the report
    when the descriptor uses no report IDs).  ``usages`` are ``(page, id)`` pairs: for a
    variable field one per value (the last repeats when the descriptor lists fewer), for
    an array field the usages its values select (``value - logical_min`` indexes them).
    """

    kind: Kind
    report_id: int
    bit_offset: int
    bit_size: int
    count: int
    logical_min: int
    logical_max: int
    flags: int
    usages: tuple[tuple[int, int], ...]
    application: tuple[int, int] | None

    @property
    def is_constant(self) -> bool:
        return bool(self.flags & CONSTANT)

    @property
    def is_variable(self) -> bool:
        return bool(self.flags & VARIABLE)

    @property
    def signed(self) -> bool:
        return self.logical_min < 0

    def usage_at(self, index: int) -> tuple[int, int] | None:
        """The usage of value ``index`` of a variable field."""
        if not self.usages:
            return None
        return self.usages[min(index, len(self.usages) - 1)]


@dataclass(frozen=True)
class ReportDescriptor:
    """Every field of a descriptor, and the report IDs and sizes it defines."""

    fields: tuple[Field, ...]
    applications: tuple[tuple[int, int], ...]
    uses_report_ids: bool

    def inputs(self) -> list[Field]:
        return [f for f in self.fields if f.kind == "input"]

    def input_report_ids(self) -> list[int]:
        return sorted({f.report_id for f in self.inputs()})

    def report_bytes(self, report_id: int, kind: Kind = "input") -> int:
        """Length in bytes of a report, including the report ID byte when IDs are used."""
        bits = max((f.bit_offset + f.bit_size * f.count for f in self.fields
                    if f.kind == kind and f.report_id == report_id), default=0)
        return (bits + 7) // 8 + (1 if self.uses_report_ids else 0)


@dataclass
class _Globals:
    usage_page: int = 0
    logical_min: int = 0
    logical_max: int = 0
    logical_max_raw: int = 0
    logical_max_size: int = 0
    report_size: int = 0
    report_count: int = 0
    report_id: int = 0


@dataclass
class _Locals:
    usages: list[tuple[int, int]] = field(default_factory=list)
    usage_min: tuple[int, int] | None = None


def _signed(value: int, size: int) -> int:
    if size == 0:
        return 0
    bits = 8 * size
    return value - (1 << bits) if value & (1 << (bits - 1)) else value


def parse_descriptor(data: bytes | bytearray | list[int], device: str = "device") -> ReportDescriptor:
    """Parse a report descriptor; :class:`DescriptorError` names ``device`` on failure."""
    raw = bytes(data)
    if not raw:
        raise DescriptorError(f"{device}: the report descriptor is empty")
    g = _Globals()
    stack: list[_Globals] = []
    loc = _Locals()
    collections: list[tuple[int, int, int]] = []  # (type, page, usage)
    applications: list[tuple[int, int]] = []
    fields: list[Field] = []
    offsets: dict[tuple[str, int], int] = {}
    uses_ids = False
    i = 0
    while i < len(raw):
        prefix = raw[i]
        if prefix == 0xFE:  # long item: skip
            if i + 2 >= len(raw):
                raise DescriptorError(f"{device}: truncated long item at byte {i}")
            i += 3 + raw[i + 1]
            continue
        size = (0, 1, 2, 4)[prefix & 0x3]
        typ = (prefix >> 2) & 0x3
        tag = prefix >> 4
        if i + 1 + size > len(raw):
            raise DescriptorError(f"{device}: item 0x{prefix:02x} at byte {i} needs {size} data bytes, "
                                  f"the descriptor ends after {len(raw) - i - 1}")
        value = int.from_bytes(raw[i + 1:i + 1 + size], "little")
        i += 1 + size
        if typ == 0:  # main
            if tag in _MAIN_KIND:
                kind = _MAIN_KIND[tag]
                lmin, lmax = g.logical_min, g.logical_max
                if lmax < lmin and g.logical_max_raw >= 0:
                    lmax = g.logical_max_raw  # e.g. Logical Maximum (255) written in one byte
                usages = list(loc.usages)
                if not usages and loc.usage_min is not None:
                    usages = [loc.usage_min]
                key = (kind, g.report_id)
                off = offsets.get(key, 0)
                if g.report_size * g.report_count + off > _MAX_REPORT_BITS:
                    raise DescriptorError(f"{device}: report 0x{g.report_id:02x} grows to more than "
                                          f"{_MAX_REPORT_BITS // 8} bytes at byte {i - 1 - size} "
                                          f"({g.report_count} x {g.report_size} bits)")
                app = next(((p, u) for t, p, u in reversed(collections) if t == 1), None)
                if g.report_size > 0 and g.report_count > 0:
                    fields.append(Field(kind, g.report_id, off, g.report_size, g.report_count, lmin, lmax,
                                        value, tuple(usages), app))
                offsets[key] = off + g.report_size * g.report_count
            elif tag == _COLLECTION:
                usage = loc.usages[0] if loc.usages else (g.usage_page, 0)
                collections.append((value, usage[0], usage[1]))
                if value == 1:
                    applications.append(usage)
            elif tag == _END_COLLECTION:
                if not collections:
                    raise DescriptorError(f"{device}: End Collection without a Collection at byte {i - 1 - size}")
                collections.pop()
            else:
                raise DescriptorError(f"{device}: unknown main item tag 0x{tag:x} at byte {i - 1 - size}")
            loc = _Locals()
        elif typ == 1:  # global
            if tag == 0x0:
                g.usage_page = value
            elif tag == 0x1:
                g.logical_min = _signed(value, size)
            elif tag == 0x2:
                g.logical_max = _signed(value, size)
                g.logical_max_raw = value
                g.logical_max_size = size
            elif tag == 0x7:
                g.report_size = value
            elif tag == 0x8:
                if value == 0:
                    raise DescriptorError(f"{device}: Report ID 0 is reserved (byte {i - 1 - size})")
                g.report_id = value
                uses_ids = True
            elif tag == 0x9:
                g.report_count = value
            elif tag == 0xA:
                stack.append(replace(g))
            elif tag == 0xB:
                if not stack:
                    raise DescriptorError(f"{device}: Pop without Push at byte {i - 1 - size}")
                g = stack.pop()
            # physical range, unit and unit exponent are not needed here
        elif typ == 2:  # local
            page_of = (lambda v, s, g=g: (v >> 16, v & 0xFFFF) if s == 4 else (g.usage_page, v))
            if tag == 0x0:
                loc.usages.append(page_of(value, size))
            elif tag == 0x1:
                loc.usage_min = page_of(value, size)
            elif tag == 0x2:
                if loc.usage_min is None:
                    raise DescriptorError(f"{device}: Usage Maximum without Usage Minimum at byte {i - 1 - size}")
                page, lo = loc.usage_min
                hi = page_of(value, size)[1]
                if hi < lo or hi - lo > 0xFFFF:
                    raise DescriptorError(f"{device}: usage range {lo}..{hi} is invalid")
                loc.usages.extend((page, u) for u in range(lo, hi + 1))
                loc.usage_min = None
        else:
            raise DescriptorError(f"{device}: reserved item type at byte {i - 1 - size}")
    if collections:
        raise DescriptorError(f"{device}: {len(collections)} collection(s) not closed at the end of the descriptor")
    if not fields:
        raise DescriptorError(f"{device}: the report descriptor defines no fields")
    return ReportDescriptor(tuple(fields), tuple(applications), uses_ids)


def extract(report: bytes, f: Field, uses_report_ids: bool, index: int = 0) -> int:
    """Value ``index`` of field ``f`` from ``report`` (signed when the logical min is < 0)."""
    base = 8 if uses_report_ids else 0
    start = base + f.bit_offset + index * f.bit_size
    end = start + f.bit_size
    if end > 8 * len(report):
        raise IndexError("report too short for this field")
    first, last = start // 8, (end - 1) // 8
    chunk = int.from_bytes(report[first:last + 1], "little")
    v = (chunk >> (start - 8 * first)) & ((1 << f.bit_size) - 1)
    if f.signed and v & (1 << (f.bit_size - 1)):
        v -= 1 << f.bit_size
    return v
