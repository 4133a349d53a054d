"""Report bytes built from the public layouts (REFERENCES.md 9) and the real report
descriptors of Sony pads that hid-tools carries (read as data, never imported)."""

from __future__ import annotations

import ast
import importlib.util
import zlib
from pathlib import Path
from types import SimpleNamespace

import pytest


def _crc(data: bytes) -> bytes:
    return (zlib.crc32(b"\xa1" + data) & 0xFFFFFFFF).to_bytes(4, "little")


def ds4_payload(lx=128, ly=128, rx=128, ry=128, hat=8, face=0, b1=0, b2=0, l2=0, r2=0) -> bytes:
    """The 9 bytes every DualShock 4 state report starts with (after its header)."""
    return bytes([lx, ly, rx, ry, (hat & 0x0F) | face, b1, b2, l2, r2])


def ds4_usb(**kw) -> bytes:
    r = bytearray(64)
    r[0] = 0x01
    r[1:10] = ds4_payload(**kw)
    return bytes(r)


def ds4_bt(**kw) -> bytes:
    r = bytearray(78)
    r[0], r[1], r[2] = 0x11, 0xC0, 0x00   # bit 7 of byte 1: input data present
    r[3:12] = ds4_payload(**kw)
    r[74:78] = _crc(bytes(r[:74]))
    return bytes(r)


def ds4_bt_short(**kw) -> bytes:
    return b"\x01" + ds4_payload(**kw)


def dualsense_payload(lx=128, ly=128, rx=128, ry=128, l2=0, r2=0, hat=8, face=0, b1=0, b2=0) -> bytes:
    return bytes([lx, ly, rx, ry, l2, r2, 0, (hat & 0x0F) | face, b1, b2])


def dualsense_usb(**kw) -> bytes:
    r = bytearray(64)
    r[0] = 0x01
    r[1:11] = dualsense_payload(**kw)
    return bytes(r)


def dualsense_bt(**kw) -> bytes:
    r = bytearray(78)
    r[0], r[1] = 0x31, 0x00
    r[2:12] = dualsense_payload(**kw)
    r[74:78] = _crc(bytes(r[:74]))
    return bytes(r)


def _pack12(x: int, y: int) -> bytes:
    return bytes([x & 0xFF, ((x >> 8) & 0x0F) | ((y & 0x0F) << 4), (y >> 4) & 0xFF])


def switch_full(lx=2048, ly=2048, rx=2048, ry=2048, right=0, shared=0, left=0, length=64) -> bytes:
    r = bytearray(length)
    r[0], r[1], r[2] = 0x30, 0x2A, 0x8E
    r[3], r[4], r[5] = right, shared, left
    r[6:9] = _pack12(lx, ly)
    r[9:12] = _pack12(rx, ry)
    return bytes(r)


def xbox_bt(lx=0x8000, ly=0x8000, rx=0x8000, ry=0x8000, lt=0, rt=0, hat=0, b14=0, b15=0, b16=0) -> bytes:
    r = bytearray([0x01])
    for v in (lx, ly, rx, ry, lt, rt):
        r += int(v).to_bytes(2, "little")
    r += bytes([hat, b14, b15, b16])
    return bytes(r)


def sony_descriptors() -> dict[str, bytes]:
    """The report descriptors in hid-tools' hidtools/device/sony_gamepad.py (GPL, test-only:
    the file is parsed as data with ast; nothing of it is imported or copied)."""
    spec = importlib.util.find_spec("hidtools")
    assert spec is not None and spec.submodule_search_locations, "hid-tools is not installed (require_tool)"
    path = Path(list(spec.submodule_search_locations)[0]) / "device" / "sony_gamepad.py"
    tree = ast.parse(path.read_text())
    out = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.ClassDef):
            for st in node.body:
                if isinstance(st, ast.Assign) and getattr(st.targets[0], "id", "") == "report_descriptor":
                    out[node.name] = bytes(ast.literal_eval(st.value))
    assert {"PS3Controller", "PS4ControllerUSB", "PS4ControllerBluetooth", "PS5ControllerUSB",
            "PS5ControllerBluetooth"} <= set(out)
    return out


@pytest.fixture
def reports() -> SimpleNamespace:
    return SimpleNamespace(ds4_usb=ds4_usb, ds4_bt=ds4_bt, ds4_bt_short=ds4_bt_short, dualsense_usb=dualsense_usb,
                           dualsense_bt=dualsense_bt, switch_full=switch_full, xbox_bt=xbox_bt, crc=_crc)


@pytest.fixture(scope="session")
def descriptors(require_tool) -> dict[str, bytes]:
    require_tool("hidtools")     # fails unless FACED_TEST_ALLOW_MISSING names it
    return sony_descriptors()
