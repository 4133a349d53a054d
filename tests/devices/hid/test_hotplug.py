"""Hot-plug through the real reader thread and the real rig source.

There is no HID device here, so the hidapi *library* is replaced by a stand-in with the
same module API (``enumerate``, ``device().open_path/read/get_report_descriptor/
get_feature_report/write/close``) that serves report bytes built from the public
layouts; everything of faced's (HidGamepadReader, decoders, RigSource) is the real code.
"""

from __future__ import annotations

import threading
import time
from collections import deque

import pytest

from faced.devices.hid.hidapi_adapter import HidGamepadReader
from faced.schema import build
from faced.sources.rig import RigOptions, RigSource
from support.wait import until


class StandInHidapi:
    """hidapi's module API over a list of 'plugged' pads, each with a report queue."""

    def __init__(self) -> None:
        self.pads: dict[bytes, dict] = {}
        self.lock = threading.Lock()
        self.writes: list[bytes] = []
        self.features: list[int] = []
        self.spi: bytes | None = None   # what a Switch Pro's SPI flash answers

    def plug(self, path: bytes, vid: int, pid: int, product: str, bus: int = 1, descriptor: bytes = b"",
             usage=(0x01, 0x05)) -> None:
        with self.lock:
            self.pads[path] = {"info": {"path": path, "vendor_id": vid, "product_id": pid, "serial_number": "SN1",
                                        "manufacturer_string": "Test", "product_string": product,
                                        "interface_number": 0, "usage_page": usage[0], "usage": usage[1],
                                        "bus_type": bus},
                               "queue": deque(), "descriptor": descriptor}

    def unplug(self, path: bytes) -> None:
        with self.lock:
            self.pads.pop(path, None)

    def send(self, path: bytes, report: bytes) -> None:
        with self.lock:
            self.pads[path]["queue"].append(report)

    def enumerate(self, vid: int = 0, pid: int = 0) -> list[dict]:
        with self.lock:
            return [dict(p["info"]) for p in self.pads.values()]

    def device(self) -> StandInDevice:
        return StandInDevice(self)


class StandInDevice:
    def __init__(self, lib: StandInHidapi) -> None:
        self.lib, self.path = lib, None

    def open_path(self, path: bytes) -> None:
        if path not in self.lib.pads:
            raise OSError("open failed")
        self.path = path

    def get_report_descriptor(self) -> list[int]:
        return list(self.lib.pads[self.path]["descriptor"])

    def get_feature_report(self, report_id: int, length: int) -> list[int]:
        self.lib.features.append(report_id)
        return [report_id] + [0] * (length - 1)

    def write(self, data: bytes) -> int:
        data = bytes(data)
        self.lib.writes.append(data)
        if data[0] == 0x01 and data[10] == 0x10 and self.lib.spi is not None:   # Switch: SPI flash read
            addr, length = int.from_bytes(data[11:15], "little"), data[15]
            reply = bytearray(64)
            reply[0], reply[13], reply[14] = 0x21, 0x90, 0x10
            reply[15:19], reply[19] = addr.to_bytes(4, "little"), length
            reply[20:20 + length] = self.lib.spi[:length]
            with self.lib.lock:
                self.lib.pads[self.path]["queue"].append(bytes(reply))
        return len(data)

    def read(self, n: int, timeout_ms: int = 0) -> list[int]:
        with self.lib.lock:
            pad = self.lib.pads.get(self.path)
            if pad is None:
                raise OSError("read error")   # what hidraw reports once the node is gone
            if pad["queue"]:
                return list(pad["queue"].popleft())[:n]
        time.sleep(timeout_ms / 1000.0 / 10)
        return []

    def close(self) -> None:
        self.path = None


def _until(pred, timeout=5.0) -> bool:
    return until(pred, timeout, 0.01)


def _ds4(lx=128) -> bytes:
    r = bytearray(64)
    r[0] = 0x01
    r[1:10] = bytes([lx, 128, 128, 128, 8, 0, 0, 0, 0])
    return bytes(r)


@pytest.mark.parametrize("policy,after", [("hold", 1.0), ("neutral", 0.0)])
def test_plug_steer_unplug_replug(policy, after):
    lib = StandInHidapi()
    src = RigSource("rig", build(RigOptions, {"gamepad": "none", "on_disconnect": policy, "dead_zone": 0.1,
                                              "outer": 1.0, "curve": 1.0}))
    src.start()
    reader = HidGamepadReader("auto", src._on_report, src._on_attach, src._on_detach, src._on_waiting,
                              poll_s=0.02, read_timeout_ms=20, sys_root="/nonexistent", mod=lib)
    reader.start()
    try:
        assert _until(lambda: "no gamepad found" in src.health()["message"])
        assert src.health()["state"] == "waiting"
        # plugged in later: found on the next poll
        lib.plug(b"/dev/hidraw7", 0x054C, 0x09CC, "Wireless Controller")
        assert _until(lambda: src.health()["state"] == "ok")
        assert src.health()["gamepad"]["profile"] == "dualshock4"
        lib.send(b"/dev/hidraw7", _ds4(lx=255))
        assert _until(lambda: src.sample(1.0).extra["point"][0] > 0.99)
        # unplugged: noticed, the point held or back to neutral
        lib.unplug(b"/dev/hidraw7")
        assert _until(lambda: src.health()["state"] == "waiting" and "unplugged" in src.health()["message"])
        assert src.sample(2.0).extra["point"][0] == pytest.approx(after, abs=0.01)
        assert src.health()["counters"]["detached"] == 1
        # plugged again: attaches again
        lib.plug(b"/dev/hidraw8", 0x054C, 0x09CC, "Wireless Controller")
        assert _until(lambda: src.health()["state"] == "ok")
        assert src.health()["counters"]["attached"] == 2
    finally:
        reader.stop()
        src.stop()


def test_generic_pad_uses_its_descriptor_and_bad_ones_are_named(descriptors):
    lib = StandInHidapi()
    msgs: list[str] = []
    attached: list[dict] = []
    got: list[bytes] = []
    lib.plug(b"/dev/hidraw3", 0x1234, 0x0001, "Mouse-shaped pad", descriptor=bytes.fromhex(
        "05 01 09 05 a1 01 05 09 19 01 29 04 15 00 25 01 75 01 95 04 81 02 95 04 81 03 c0"))
    reader = HidGamepadReader("auto", lambda r, d: got.append(r), attached.append, lambda r: None, msgs.append,
                              poll_s=0.02, sys_root="/nonexistent", mod=lib)
    reader.start()
    try:
        assert _until(lambda: any("no X and Y axes" in m for m in msgs))
        assert "Mouse-shaped pad (1234:0001, /dev/hidraw3)" in msgs[-1]
        lib.unplug(b"/dev/hidraw3")
        lib.plug(b"/dev/hidraw4", 0x1234, 0x0002, "Class pad", descriptor=descriptors["PS3Controller"],
                 usage=(0x01, 0x04))
        assert _until(lambda: bool(attached))
        assert attached[0]["profile"] == "generic" and attached[0]["id"] == "1234:0002"
        lib.send(b"/dev/hidraw4", bytes([0x01]) + bytes(48))
        assert _until(lambda: bool(got))
    finally:
        reader.stop()


def _pack12(a: int, b: int) -> bytes:
    return bytes([a & 0xFF, ((a >> 8) & 0x0F) | ((b & 0x0F) << 4), b >> 4])


def test_init_sequences_are_sent_at_open():
    lib = StandInHidapi()
    # factory calibration: left (max above, centre, min below) x/y, right (centre, min, max)
    lib.spi = (_pack12(1500, 1400) + _pack12(2000, 2100) + _pack12(1300, 1200)
               + _pack12(1950, 2050) + _pack12(1100, 1000) + _pack12(1250, 1350))
    decoders: list = []
    attached: list[dict] = []
    lib.plug(b"/dev/hidraw1", 0x057E, 0x2009, "Pro Controller", bus=2, usage=(0x01, 0x04))
    lib.plug(b"/dev/hidraw2", 0x054C, 0x05C4, "Wireless Controller", bus=2)
    for sel in ("057e:2009", "path:/dev/hidraw2"):
        reader = HidGamepadReader(sel, lambda r, d: decoders.append(d), attached.append, lambda r: None,
                                  lambda m: None, poll_s=0.02, sys_root="/nonexistent", mod=lib)
        reader.start()
        try:
            assert _until(lambda sel=sel: len(attached) == (1 if sel.startswith("057e") else 2))
            if sel.startswith("057e"):
                lib.send(b"/dev/hidraw1", bytes([0x30]) + bytes(63))
                assert _until(lambda: bool(decoders))
        finally:
            reader.stop()
    # Switch Pro over Bluetooth: the subcommands (49-byte reports), no USB handshake
    assert [w[10] for w in lib.writes] == [0x10, 0x48, 0x03] and all(len(w) == 49 for w in lib.writes)
    assert lib.writes[0][11:16] == bytes([0x3D, 0x60, 0, 0, 18]) and lib.writes[2][11] == 0x30
    # ... and the factory calibration it answered scales the sticks
    sw = next(d for d in decoders if d.profile == "switch-pro")
    s = sw.decode(bytes([0x30, 0, 0x8E, 0, 0, 0]) + _pack12(2000 + 1500, 2100 - 1200)
                  + _pack12(1950 - 1100, 2050 + 1350) + bytes(52))
    assert (s.lx, s.ly, s.rx, s.ry) == pytest.approx((1.0, -1.0, -1.0, 1.0))
    # DualShock 4 over Bluetooth: feature report 0x02 switches it to full reports
    assert lib.features == [0x02]


def test_a_failing_hidapi_enumerate_is_reported_and_polling_goes_on():
    class Broken(StandInHidapi):
        calls = 0

        def enumerate(self, vid=0, pid=0):
            Broken.calls += 1
            if Broken.calls < 3:
                raise OSError("udev is not running")
            return super().enumerate(vid, pid)

    lib = Broken()
    msgs: list[str] = []
    reader = HidGamepadReader("auto", lambda r, d: None, lambda i: None, lambda r: None, msgs.append,
                              poll_s=0.02, sys_root="/nonexistent", mod=lib)
    reader.start()
    try:
        assert _until(lambda: any("no gamepad found" in m for m in msgs))
    finally:
        reader.stop()
    assert "looking for a gamepad failed: OSError: udev is not running" in msgs[0]
