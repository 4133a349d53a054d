"""HID: the descriptor parser on real descriptors and spec-built ones, the profiles on
report bytes built from the public layouts, bad reports, and hidapi itself."""

from __future__ import annotations

import random
from pathlib import Path

import pytest

from faced.devices.hid import (DescriptorError, GamepadState, ReportError, enumerate_gamepads, list_gamepads,
                               make_decoder, match_profile, parse_descriptor, parse_selector, switch_init_reports,
                               xbox_usb_devices)
from faced.devices.hid.descriptor import extract
from faced.devices.hid.hidapi_adapter import HidGamepadReader, backend, select_device
from faced.devices.hid.linux import permission_message

# A class-compliant gamepad written item by item from the HID 1.11 spec: report ID 3,
# ten buttons, a hat with a null state, four signed 16-bit axes, Simulation brake and
# accelerator (10-bit).
ROOT = Path(__file__).resolve().parents[3]

SPEC_PAD = bytes.fromhex(
    "05 01 09 05 a1 01"          # Usage Page (Generic Desktop), Usage (Game Pad), Collection (Application)
    " 85 03"                     # Report ID (3)
    " 05 09 19 01 29 0a 15 00 25 01 75 01 95 0a 81 02"   # ten buttons, 1 bit each
    " 75 06 95 01 81 03"         # 6 bits of padding (constant)
    " 05 01 09 39 15 00 25 07 35 00 46 3b 01 65 14 75 04 95 01 81 42"  # hat 0..7, null state
    " 75 04 95 01 81 03"         # padding
    " 09 30 09 31 09 32 09 35 16 00 80 26 ff 7f 75 10 95 04 81 02"     # X Y Z Rz, -32768..32767
    " 05 02 09 c5 09 c4 15 00 26 ff 03 75 10 95 02 81 02"              # brake, accelerator 0..1023
    " c0")

# The boot mouse of the HID 1.11 spec (Appendix E.10): no joystick or gamepad collection.
SPEC_MOUSE = bytes.fromhex("05 01 09 02 a1 01 09 01 a1 00 05 09 19 01 29 03 15 00 25 01 95 03 75 01 81 02"
                           " 95 01 75 05 81 01 05 01 09 30 09 31 15 81 25 7f 75 08 95 02 81 06 c0 c0")


def spec_pad_report(buttons=0, hat=8, x=0, y=0, z=0, rz=0, brake=0, accel=0) -> bytes:
    r = bytes([0x03]) + (buttons & 0x3FF).to_bytes(2, "little") + bytes([hat & 0x0F])
    for v in (x, y, z, rz):
        r += int(v).to_bytes(2, "little", signed=True)
    return r + brake.to_bytes(2, "little") + accel.to_bytes(2, "little")


# ---- the parser ------------------------------------------------------------------------

def test_parser_reads_a_spec_built_gamepad():
    d = parse_descriptor(SPEC_PAD, "spec pad")
    assert d.uses_report_ids and d.applications == ((0x01, 0x05),)
    assert d.input_report_ids() == [3] and d.report_bytes(3) == 16
    axes = [f for f in d.inputs() if f.usages and f.usages[0] == (0x01, 0x30)]
    assert len(axes) == 1 and axes[0].count == 4 and axes[0].bit_offset == 24
    assert (axes[0].logical_min, axes[0].logical_max) == (-32768, 32767)
    hat = next(f for f in d.inputs() if f.usages == ((0x01, 0x39),))
    assert (hat.logical_min, hat.logical_max, hat.bit_offset, hat.bit_size) == (0, 7, 10 + 6, 4)
    r = spec_pad_report(x=-1234, y=32767)
    assert extract(r, axes[0], True, 0) == -1234 and extract(r, axes[0], True, 1) == 32767


def test_generic_decoder_on_the_spec_pad():
    dec = make_decoder("generic", SPEC_PAD, "spec pad")
    s = dec.decode(spec_pad_report(buttons=0b1000000101, hat=2, x=32767, y=-32768, z=0, rz=16384,
                                   brake=1023, accel=0))
    assert s.lx == pytest.approx(1.0) and s.ly == pytest.approx(1.0)      # y up: HID -32768 is up
    assert s.rx == pytest.approx(0.0, abs=1e-4) and s.ry == pytest.approx(-0.5, abs=1e-3)
    assert s.lt == pytest.approx(1.0) and s.rt == 0.0
    assert s.hat == 2 and {"b1", "b3", "b10", "dpad_right"} <= s.buttons and "b2" not in s.buttons
    assert dec.decode(spec_pad_report(hat=8)).hat == -1                    # null state: centred


def test_parser_reads_the_real_sony_descriptors(descriptors):
    for name, raw in descriptors.items():
        d = parse_descriptor(raw, name)
        assert d.applications[0] in ((0x01, 0x04), (0x01, 0x05)), name
        dec = make_decoder("generic", raw, name)
        assert {0x30, 0x31, 0x32, 0x35} <= set(dec.axes), name
    assert parse_descriptor(descriptors["PS4ControllerUSB"]).report_bytes(1) == 64
    bt = parse_descriptor(descriptors["PS4ControllerBluetooth"])
    assert {0x01, 0x11, 0x19} <= set(bt.input_report_ids())


def test_generic_decoding_of_ds4_reports_matches_the_profile(descriptors, reports):
    """The descriptor-driven decoder and the hand-written layout agree on the same bytes."""
    generic = make_decoder("generic", descriptors["PS4ControllerUSB"], "DS4 via its descriptor")
    profile = make_decoder("dualshock4")
    rnd = random.Random(5)
    for _ in range(50):
        kw = dict(lx=rnd.randrange(256), ly=rnd.randrange(256), rx=rnd.randrange(256), ry=rnd.randrange(256),
                  hat=rnd.choice([0, 2, 5, 8]), face=rnd.choice([0, 0x20, 0x50]), l2=rnd.randrange(256))
        r = reports.ds4_usb(**kw)
        g, p = generic.decode(r), profile.decode(r)
        assert (g.lx, g.ly, g.rx, g.ry) == pytest.approx((p.lx, p.ly, p.rx, p.ry), abs=1e-9)
        assert g.hat == p.hat
        # the descriptor numbers the face buttons square=1, cross=2, circle=3, triangle=4
        for bit, b, named in ((0x10, "b1", "square"), (0x20, "b2", "cross"), (0x40, "b3", "circle")):
            assert (b in g.buttons) == (named in p.buttons) == bool(kw["face"] & bit)


def test_generic_decoder_on_the_ps3_descriptor(descriptors):
    d = parse_descriptor(descriptors["PS3Controller"])
    dec = make_decoder("generic", descriptors["PS3Controller"], "PS3")
    size = d.report_bytes(1)
    r = bytearray(size)
    r[0] = 0x01
    x_field = dec.axes[0x30].field
    r[1 + x_field.bit_offset // 8] = 255
    s = dec.decode(bytes(r))
    assert s.lx == pytest.approx(1.0)


def test_descriptor_errors_name_the_device():
    with pytest.raises(DescriptorError, match="USB mouse: the report descriptor has no joystick or gamepad collection"):
        make_decoder("generic", SPEC_MOUSE, "USB mouse")
    with pytest.raises(DescriptorError, match="pad X: item 0x26 at byte 2 needs 2 data bytes"):
        parse_descriptor(bytes.fromhex("05 01 26 ff"), "pad X")
    with pytest.raises(DescriptorError, match="pad Y: 1 collection\\(s\\) not closed"):
        parse_descriptor(SPEC_PAD[:-1], "pad Y")
    with pytest.raises(DescriptorError, match="pad Z: End Collection without a Collection"):
        parse_descriptor(bytes.fromhex("c0"), "pad Z")
    with pytest.raises(DescriptorError, match="empty"):
        parse_descriptor(b"", "pad E")
    huge = bytes.fromhex("05 01 09 05 a1 01 75 08 97 ff ff ff 00 81 02 c0")   # Report Count 16M
    with pytest.raises(DescriptorError, match="pad H: report 0x00 grows to more than 16384 bytes"):
        parse_descriptor(huge, "pad H")
    no_axes = bytes.fromhex("05 01 09 05 a1 01 05 09 19 01 29 04 15 00 25 01 75 01 95 04 81 02 95 04 81 03 c0")
    with pytest.raises(DescriptorError, match="buttons only: .* no X and Y axes"):
        make_decoder("generic", no_axes, "buttons only")


# ---- the profiles ------------------------------------------------------------------------

def test_dualshock4_usb_and_bluetooth(reports):
    dec = make_decoder("dualshock4")
    s = dec.decode(reports.ds4_usb(lx=255, ly=0, rx=0, ry=255, hat=4, face=0x20, b1=0x01 | 0x10, b2=0x01, l2=200))
    assert (s.lx, s.ly, s.rx, s.ry) == pytest.approx((1.0, 1.0, -1.0, -1.0))
    assert s.hat == 4 and s.lt == pytest.approx(200 / 255)
    assert {"south", "cross", "l1", "select", "share", "home", "ps", "dpad_down"} <= s.buttons
    assert "east" not in s.buttons
    bt = dec.decode(reports.ds4_bt(lx=0, face=0x80, b1=0x20))
    assert bt.lx == pytest.approx(-1.0) and {"north", "triangle", "start", "options"} <= bt.buttons
    short = dec.decode(reports.ds4_bt_short(ly=0))
    assert short.ly == pytest.approx(1.0) and short.hat == -1


def test_dualsense_usb_and_bluetooth(reports):
    dec = make_decoder("dualsense")
    s = dec.decode(reports.dualsense_usb(lx=0, ry=0, l2=255, r2=128, hat=6, face=0x40, b1=0x10, b2=0x04))
    assert s.lx == pytest.approx(-1.0) and s.ry == pytest.approx(1.0) and s.lt == 1.0
    assert s.rt == pytest.approx(128 / 255) and s.hat == 6
    assert {"east", "circle", "select", "create", "mute", "dpad_left"} <= s.buttons
    bt = dec.decode(reports.dualsense_bt(lx=255, b2=0x01))
    assert bt.lx == pytest.approx(1.0) and "home" in bt.buttons


def test_switch_pro_full_report_and_init_sequence(reports):
    dec = make_decoder("switch-pro")
    s = dec.decode(reports.switch_full(lx=2048 + 1600, ly=2048 - 800, right=0x08 | 0x80, shared=0x10, left=0x02 | 0x04))
    assert s.lx == pytest.approx(1.0) and s.ly == pytest.approx(-0.5)      # Switch sticks are +y up already
    assert {"east", "a", "r2", "zr", "home", "dpad_up", "dpad_right"} <= s.buttons and s.hat == 1
    assert dec.decode(bytes([0x81, 0x02] + [0] * 62)) is None              # USB command ack
    bt = dec.decode(reports.switch_full(rx=2048 - 1600, length=49))
    assert bt.rx == pytest.approx(-1.0)
    usb = switch_init_reports(bluetooth=False)
    assert [r[:2] for r in usb[:3]] == [b"\x80\x02", b"\x80\x03", b"\x80\x02"] and usb[-1][:2] == b"\x80\x04"
    assert all(len(r) == 64 for r in usb)
    mode = next(r for r in usb if r[0] == 0x01 and r[10] == 0x03)
    assert mode[11] == 0x30 and mode[2:10] == bytes([0, 1, 0x40, 0x40, 0, 1, 0x40, 0x40])
    btseq = switch_init_reports(bluetooth=True)
    assert all(len(r) == 49 and r[0] == 0x01 for r in btseq) and btseq[-1][10:12] == b"\x03\x30"


def test_switch_pro_factory_calibration():
    from faced.devices.hid.profiles import parse_switch_stick_calibration

    def pack(a, b):
        return bytes([a & 0xFF, ((a >> 8) & 0x0F) | ((b & 0x0F) << 4), b >> 4])

    # left: max above (x, y), centre, min below; right: centre, min below, max above
    data = pack(1500, 1400) + pack(2000, 2100) + pack(1300, 1200) + pack(1950, 2050) + pack(1100, 1000) \
        + pack(0xFFF, 1350)
    cal = parse_switch_stick_calibration(data)
    assert cal[0] == (2000, 1300, 1500) and cal[1] == (2100, 1200, 1400)
    assert cal[2] == (2048.0, 1600.0, 1600.0)          # 0xFFF: unprogrammed, nominal values
    assert cal[3] == (2050, 1000, 1350)
    dec = make_decoder("switch-pro")
    reply = bytearray(64)
    reply[0], reply[13], reply[14], reply[15:19], reply[19] = 0x21, 0x90, 0x10, (0x603D).to_bytes(4, "little"), 18
    reply[20:38] = data
    assert dec.take_reply(bytes(reply)) and dec.calibration == cal
    report = bytearray(64)
    report[0], report[6:9], report[9:12] = 0x30, pack(2000 - 650, 2100 + 700), pack(2048, 2050 - 500)
    s = dec.decode(bytes(report))
    assert (s.lx, s.ly, s.ry) == pytest.approx((-0.5, 0.5, -0.5))
    with pytest.raises(ReportError):
        parse_switch_stick_calibration(data[:10])


def test_xbox_wireless_bluetooth(reports):
    dec = make_decoder("xbox-bt")
    s = dec.decode(reports.xbox_bt(lx=0xFFFF, ly=0, rt=1023, hat=3, b14=0x01 | 0x40, b15=0x08))
    assert s.lx == pytest.approx(1.0) and s.ly == pytest.approx(1.0) and s.rt == 1.0
    assert s.hat == 2 and {"south", "a", "l1", "lb", "start", "menu", "r2", "dpad_right"} <= s.buttons
    g = dec.decode(bytes([0x02, 0x01]))
    assert "guide" in g.buttons and g.lx == pytest.approx(1.0)
    # byte 16 bit 0: Share on a Series pad, View on an older One S firmware
    assert "share" in make_decoder("xbox-bt", product_id=0x0B13).decode(reports.xbox_bt(b16=0x01)).buttons
    assert "view" in make_decoder("xbox-bt", product_id=0x02FD).decode(reports.xbox_bt(b16=0x01)).buttons
    # the 16-byte report of One S firmware 3.1: X 0x04, Y 0x08, LB 0x10, view 0x40; LS in byte 15
    old = reports.xbox_bt(b14=0x04 | 0x10 | 0x40, b15=0x01)[:16]
    s16 = make_decoder("xbox-bt", product_id=0x02E0).decode(old)
    assert {"west", "x", "l1", "lb", "select", "view", "l3"} <= s16.buttons and "north" not in s16.buttons


def test_profiles_are_matched_by_vendor_and_product():
    assert match_profile(0x054C, 0x09CC) == "dualshock4"
    assert match_profile(0x054C, 0x0CE6) == "dualsense"
    assert match_profile(0x057E, 0x2009) == "switch-pro"
    assert match_profile(0x045E, 0x0B13) == "xbox-bt"
    assert match_profile(0x1234, 0x5678) is None


# ---- bad reports -------------------------------------------------------------------------

@pytest.mark.parametrize("profile,main_id", [("dualshock4", 0x01), ("dualsense", 0x31), ("switch-pro", 0x30),
                                             ("xbox-bt", 0x01)])
def test_short_unknown_and_garbage_reports_raise_report_errors(profile, main_id):
    dec = make_decoder(profile)
    with pytest.raises(ReportError) as e:
        dec.decode(bytes([main_id, 0x80]))
    assert e.value.reason == "short"
    with pytest.raises(ReportError) as e:
        dec.decode(bytes([0x7E]) + bytes(63))
    assert e.value.reason == "unknown_id"
    rnd = random.Random(profile)
    for _ in range(300):   # garbage: never anything but a state, None or a ReportError
        raw = bytes(rnd.randrange(256) for _ in range(rnd.randrange(1, 90)))
        try:
            out = dec.decode(raw)
        except ReportError as err:
            assert err.reason in ("short", "unknown_id", "bad_crc")
        else:
            assert out is None or isinstance(out, GamepadState)


def test_bluetooth_crc_is_checked(reports):
    r = bytearray(reports.ds4_bt(lx=10))
    r[5] ^= 0xFF
    with pytest.raises(ReportError) as e:
        make_decoder("dualshock4").decode(bytes(r))
    assert e.value.reason == "bad_crc"
    r = bytearray(reports.dualsense_bt())
    r[76] ^= 1
    with pytest.raises(ReportError, match="CRC"):
        make_decoder("dualsense").decode(bytes(r))


def test_generic_decoder_rejects_unknown_ids_and_short_reports():
    dec = make_decoder("generic", SPEC_PAD, "spec pad")
    with pytest.raises(ReportError) as e:
        dec.decode(bytes([0x04]) + bytes(15))
    assert e.value.reason == "unknown_id"
    with pytest.raises(ReportError) as e:
        dec.decode(spec_pad_report()[:9])
    assert e.value.reason == "short"


# ---- hidapi, selectors, Linux facts -------------------------------------------------------

def test_hidapi_enumerates_no_gamepad_here():
    import glob

    mod = backend()                       # the real hidapi (hidraw backend on Linux)
    assert mod.__name__ in ("hidraw", "hid")
    pads = enumerate_gamepads(mod)
    if not glob.glob("/dev/hidraw*"):     # CI and this machine kind: no HID device at all
        assert pads == []
        assert list_gamepads(sys_root="/nonexistent") == []
    for p in pads:                        # a developer's machine: only game controllers listed
        assert (p["usage_page"], p["usage"]) in ((1, 4), (1, 5)) or p["profile"] != "generic"


def test_reader_waits_and_says_why_with_the_real_hidapi():
    import threading

    seen: list[str] = []
    got = threading.Event()

    def waiting(msg: str) -> None:
        seen.append(msg)
        got.set()

    reader = HidGamepadReader("auto", lambda r, d: None, lambda i: None, lambda r: None, waiting,
                              poll_s=0.05, sys_root="/nonexistent")
    reader.start()
    try:
        assert got.wait(5.0)
    finally:
        reader.stop()
    assert "no gamepad found" in seen[0] and "polling" in seen[0]


def test_xbox_on_usb_is_recognised_and_explained(tmp_path):
    dev = tmp_path / "bus" / "usb" / "devices" / "1-2"      # as in sysfs: the interface is inside
    intf = dev / "1-2:1.0"
    intf.mkdir(parents=True)
    (dev / "idVendor").write_text("045e\n")
    (dev / "idProduct").write_text("0b12\n")
    (dev / "product").write_text("Xbox Wireless Controller\n")
    (intf / "bInterfaceClass").write_text("ff\n")
    (intf / "bInterfaceSubClass").write_text("47\n")
    (dev.parent / "1-2:1.0").mkdir()                          # ... and listed beside it
    found = xbox_usb_devices(tmp_path)
    assert len(found) == 1 and found[0]["product_id"] == 0x0B12 and not found[0]["supported"]
    assert "xpad" in found[0]["note"] and "Bluetooth" in found[0]["note"]
    assert list_gamepads(sys_root=str(tmp_path))[0]["product"] == "Xbox Wireless Controller"
    # ... and the reader says so while it waits
    import threading

    msgs: list[str] = []
    ev = threading.Event()
    reader = HidGamepadReader("auto", lambda r, d: None, lambda i: None, lambda r: None,
                              lambda m: (msgs.append(m), ev.set()), poll_s=0.05, sys_root=str(tmp_path))
    reader.start()
    try:
        assert ev.wait(5.0)
    finally:
        reader.stop()
    assert "xpad" in msgs[0]


def test_selectors():
    assert parse_selector("auto") == ("auto", None)
    assert parse_selector("054c:09CC") == ("id", (0x054C, 0x09CC))
    assert parse_selector("path:/dev/hidraw3") == ("path", "/dev/hidraw3")
    assert parse_selector("serial:ab:cd") == ("serial", "ab:cd")
    with pytest.raises(ValueError, match="gamepad selector 'left pad'"):
        parse_selector("left pad")
    pads = [{"path": "/dev/hidraw1", "serial": "s1", "vendor_id": 1, "product_id": 2},
            {"path": "/dev/hidraw2", "serial": "s2", "vendor_id": 0x054C, "product_id": 0x09CC}]
    assert select_device(pads, "auto") is pads[0]
    assert select_device(pads, "054c:09cc") is pads[1]
    assert select_device(pads, "serial:s2") is pads[1]
    assert select_device(pads, "path:/dev/hidraw9") is None


def test_permission_message_names_the_rule_and_group():
    msg = permission_message("/dev/hidraw0", "Wireless Controller")
    assert "systemd/70-faced-hidraw.rules" in msg and "'faced'" in msg and "/dev/hidraw0" in msg


def test_udev_rule_file_is_well_formed():
    text = (ROOT / "systemd" / "70-faced-hidraw.rules").read_text()
    rules = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    assert len(rules) >= 12
    for ln in rules:
        parts = [p.strip() for p in ln.split(", ")]
        assert parts[0] == 'KERNEL=="hidraw*"'
        assert any(p.startswith('KERNELS=="*') for p in parts)
        assert 'GROUP="faced"' in parts and 'MODE="0660"' in parts
    for vid_pid in ("054C:05C4", "054C:09CC", "054C:0CE6", "057E:2009", "045E:0B13"):
        assert vid_pid in text


def test_pure_parts_import_without_hidapi_or_scipy():
    """The pure core and the HID decoders need neither hidapi nor scipy (nor pyzmq)."""
    import subprocess
    import sys

    code = ("import sys\n"
            "for m in ('hid', 'hidraw', 'scipy', 'zmq'):\n"
            "    sys.modules[m] = None\n"
            "import faced.core.natural_neighbour, faced.core.rig, faced.core.stick, faced.devices.hid\n"
            "import faced.sources.rig\n"
            "from faced.devices.hid import make_decoder\n"
            "assert make_decoder('dualshock4').decode(bytes([1, 128, 128, 128, 128, 8, 0, 0, 0, 0])).hat == -1\n"
            "from faced.devices.hid.hidapi_adapter import backend\n"
            "try:\n"
            "    backend()\n"
            "except Exception as e:\n"
            "    print(type(e).__name__, e)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60,
                         cwd=ROOT)
    assert out.returncode == 0, out.stderr
    assert "DeviceError" in out.stdout and "requirements/gamepad.txt" in out.stdout


def test_garbage_and_mutated_descriptors_only_raise_descriptor_errors(descriptors):
    """A descriptor the parser does not understand is a clear DescriptorError naming the
    device, never another exception."""
    rnd = random.Random(11)
    samples = [bytes(rnd.randrange(256) for _ in range(rnd.randrange(1, 200))) for _ in range(300)]
    for raw in list(descriptors.values()) + [SPEC_PAD]:
        for _ in range(60):
            b = bytearray(raw)
            for _ in range(rnd.randrange(1, 4)):
                b[rnd.randrange(len(b))] = rnd.randrange(256)
            samples.append(bytes(b if rnd.random() < 0.5 else b[: rnd.randrange(1, len(b) + 1)]))
    outcomes = {"ok": 0, "error": 0}
    for raw in samples:
        try:
            dec = make_decoder("generic", raw, "fuzzed pad")
        except DescriptorError as err:
            assert str(err).startswith("fuzzed pad: ")
            outcomes["error"] += 1
            continue
        outcomes["ok"] += 1
        for _ in range(5):   # whatever it parsed, reports never raise anything but ReportError
            rep = bytes(rnd.randrange(256) for _ in range(rnd.randrange(1, 80)))
            try:
                dec.decode(rep)
            except ReportError:
                pass
    assert outcomes["ok"] > 0 and outcomes["error"] > 0
