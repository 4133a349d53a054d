"""The livelink sink, checked byte by byte against protocol/livelink.md.

The decoder here is written from the layout document alone (offsets and types in its
table); it does not call faced.wire.livelink.  Packets travel over real UDP on loopback.
"""

from __future__ import annotations

import math
import re
import socket
import struct
import time

import numpy as np
import pytest

from faced import channels
from faced.core.frame import FusedFrame
from faced.errors import ConfigErrors
from faced.schema import build
from faced.sinks.livelink import SINK, LiveLinkOptions

# The curve order of protocol/livelink.md, typed in from the document's table.
DOC_CURVES = """
EyeBlinkLeft EyeLookDownLeft EyeLookInLeft EyeLookOutLeft EyeLookUpLeft EyeSquintLeft
EyeWideLeft EyeBlinkRight EyeLookDownRight EyeLookInRight EyeLookOutRight EyeLookUpRight
EyeSquintRight EyeWideRight JawForward JawLeft JawRight JawOpen MouthClose MouthFunnel
MouthPucker MouthLeft MouthRight MouthSmileLeft MouthSmileRight MouthFrownLeft
MouthFrownRight MouthDimpleLeft MouthDimpleRight MouthStretchLeft MouthStretchRight
MouthRollLower MouthRollUpper MouthShrugLower MouthShrugUpper MouthPressLeft
MouthPressRight MouthLowerDownLeft MouthLowerDownRight MouthUpperUpLeft MouthUpperUpRight
BrowDownLeft BrowDownRight BrowInnerUp BrowOuterUpLeft BrowOuterUpRight CheekPuff
CheekSquintLeft CheekSquintRight NoseSneerLeft NoseSneerRight TongueOut
HeadYaw HeadPitch HeadRoll LeftEyeYaw LeftEyePitch LeftEyeRoll RightEyeYaw RightEyePitch
RightEyeRoll
""".split()


def decode_doc(packet: bytes) -> dict:
    """Decode one datagram following the table in protocol/livelink.md."""
    pos = 0
    version = packet[pos]
    pos += 1
    (dlen,) = struct.unpack_from(">i", packet, pos)
    pos += 4
    device = packet[pos:pos + dlen].decode("utf-8")
    pos += dlen
    (slen,) = struct.unpack_from(">i", packet, pos)
    pos += 4
    subject = packet[pos:pos + slen].decode("utf-8")
    pos += slen
    frame, sub, num, den = struct.unpack_from(">ifii", packet, pos)
    pos += 16
    count = packet[pos]
    pos += 1
    values = struct.unpack_from(">" + "f" * count, packet, pos)
    pos += 4 * count
    assert pos == len(packet), f"{len(packet) - pos} trailing bytes"
    return {"version": version, "device": device, "subject": subject, "frame": frame,
            "subframe": sub, "rate": (num, den), "count": count,
            "curves": dict(zip(DOC_CURVES, values)), "size": len(packet)}


def make_frame(weights: dict[str, float], t: float | None = None, gaze: bool = True) -> FusedFrame:
    values, covered = channels.vector(weights)
    if not gaze:
        covered[channels.GAZE_SLICE] = False
    return FusedFrame(seq=1, t=time.time() if t is None else t, mono=time.monotonic(),
                      values=values, covered=covered, drivers={}, alphas={})


@pytest.fixture
def receiver():
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(5.0)
    try:
        yield sock
    finally:
        sock.close()


def open_sink(**options) -> SINK:
    sink = SINK("unreal", build(LiveLinkOptions, options))
    sink.open()
    return sink


def test_packet_matches_documented_layout(receiver):
    port = receiver.getsockname()[1]
    sink = open_sink(targets=[f"127.0.0.1:{port}"], subject_name="Héroïne", device_id="rig-01")
    try:
        weights = {"jawOpen": 0.75, "eyeBlink_L": 0.5, "mouthSmileRight": 0.25, "tongueOut": 1.0,
                   "headYaw": 30.0, "headPitch": -10.0, "headRoll": 5.0,
                   "eyeYawLeft": 12.0, "eyePitchLeft": -3.0, "eyeYawRight": 11.0, "eyePitchRight": -4.0}
        sink.send(make_frame(weights))
        got = decode_doc(receiver.recv(2048))
    finally:
        sink.close()
    assert got["version"] == 6
    assert got["device"] == "rig-01"
    assert got["subject"] == "Héroïne"
    assert got["count"] == 61
    assert got["size"] == 270 + len("rig-01") + len("Héroïne".encode())
    assert got["rate"] == (60, 1)
    c = got["curves"]
    assert c["JawOpen"] == 0.75 and c["EyeBlinkLeft"] == 0.5 and c["MouthSmileRight"] == 0.25
    assert c["TongueOut"] == 1.0
    untouched = [n for n in DOC_CURVES[:52] if n not in ("JawOpen", "EyeBlinkLeft", "MouthSmileRight", "TongueOut")]
    assert all(c[n] == 0.0 for n in untouched)
    rad = math.radians
    for name, deg in [("HeadYaw", 30), ("HeadPitch", -10), ("HeadRoll", 5), ("LeftEyeYaw", 12),
                      ("LeftEyePitch", -3), ("RightEyeYaw", 11), ("RightEyePitch", -4)]:
        assert c[name] == pytest.approx(rad(deg), abs=1e-6), name
    assert c["LeftEyeRoll"] == 0.0 and c["RightEyeRoll"] == 0.0
    assert sink.health()["counters"]["frames"] == 1


def test_frame_time_is_a_timecode_of_the_day(receiver):
    port = receiver.getsockname()[1]
    sink = open_sink(targets=[f"127.0.0.1:{port}"], fps=30000, fps_denominator=1001)
    t = 1_700_000_000.25
    try:
        sink.send(make_frame({}, t=t))
        got = decode_doc(receiver.recv(2048))
    finally:
        sink.close()
    lt = time.localtime(t)
    seconds = lt.tm_hour * 3600 + lt.tm_min * 60 + lt.tm_sec + 0.25
    frames = seconds * 30000 / 1001
    assert got["rate"] == (30000, 1001)
    assert got["frame"] == math.floor(frames)
    assert got["subframe"] == pytest.approx(frames - math.floor(frames), abs=1e-3)
    assert 0.0 <= got["subframe"] < 1.0


@pytest.mark.parametrize("unit,scale", [("degrees", 1.0), ("normalized", 1 / 180), ("radians", math.pi / 180)])
def test_angle_units(receiver, unit, scale):
    port = receiver.getsockname()[1]
    sink = open_sink(targets=[f"127.0.0.1:{port}"], angle_unit=unit)
    try:
        sink.send(make_frame({"headYaw": 90.0, "headRoll": -45.0}))
        c = decode_doc(receiver.recv(2048))["curves"]
    finally:
        sink.close()
    assert c["HeadYaw"] == pytest.approx(90 * scale, rel=1e-6)
    assert c["HeadRoll"] == pytest.approx(-45 * scale, rel=1e-6)


def test_unknown_gaze_sends_zero_eye_rotations(receiver):
    port = receiver.getsockname()[1]
    sink = open_sink(targets=[f"127.0.0.1:{port}"])
    try:
        sink.send(make_frame({"eyeYawLeft": 20.0, "eyeLookInLeft": 0.5}, gaze=False))
        c = decode_doc(receiver.recv(2048))["curves"]
    finally:
        sink.close()
    assert c["LeftEyeYaw"] == 0.0
    assert c["EyeLookInLeft"] == 0.5  # blendshapes are not gaze rotations


def test_every_target_gets_the_packet(receiver):
    other = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    other.bind(("127.0.0.1", 0))
    other.settimeout(5.0)
    targets = [f"127.0.0.1:{receiver.getsockname()[1]}", f"localhost:{other.getsockname()[1]}"]
    v6 = None
    if socket.has_ipv6:
        try:
            v6 = socket.socket(socket.AF_INET6, socket.SOCK_DGRAM)
            v6.bind(("::1", 0))
            v6.settimeout(5.0)
            targets.append(f"[::1]:{v6.getsockname()[1]}")
        except OSError:
            v6 = None
    sink = open_sink(targets=targets)
    try:
        sink.send(make_frame({"jawOpen": 0.5}))
        for sock in [receiver, other] + ([v6] if v6 else []):
            assert decode_doc(sock.recv(2048))["curves"]["JawOpen"] == 0.5
    finally:
        sink.close()
        other.close()
        if v6:
            v6.close()
    assert sink.health()["counters"]["packets"] == len(targets)


def test_failed_send_is_counted_and_never_raises():
    # Sending to the broadcast address without SO_BROADCAST fails with EACCES on Linux.
    sink = open_sink(targets=["255.255.255.255:11111"])
    try:
        for _ in range(3):
            sink.send(make_frame({"jawOpen": 0.1}))
        health = sink.health()
    finally:
        sink.close()
    assert health["counters"]["errors"] == 3
    assert health["counters"]["frames"] == 0 and health["counters"]["dropped"] == 0   # not delivered
    assert health["counters"].get("packets", 0) == 0
    assert "255.255.255.255:11111" in health["last_error"]


@pytest.mark.parametrize("options,path", [
    ({"targets": ["localhost"]}, "targets[0]"),
    ({"targets": ["localhost:0"]}, "targets[0]"),
    ({"targets": ["a:1", "b:70000"]}, "targets[1]"),
    ({"targets": []}, "targets"),
    ({"subject_name": ""}, "subject_name"),
    ({"angle_unit": "grad"}, "angle_unit"),
    ({"fps": 0}, "fps"),
])
def test_bad_options_name_the_key(options, path):
    with pytest.raises(ConfigErrors) as info:
        build(LiveLinkOptions, options)
    assert any(e.path == path for e in info.value.errors), str(info.value)


def test_unresolvable_target_fails_at_open():
    sink = SINK("unreal", build(LiveLinkOptions, {"targets": ["no-such-host.invalid:11111"]}))
    with pytest.raises(Exception) as info:
        sink.open()
    assert "no-such-host.invalid" in str(info.value)


def test_non_finite_values_become_zero(receiver):
    port = receiver.getsockname()[1]
    sink = open_sink(targets=[f"127.0.0.1:{port}"])
    frame = make_frame({"jawOpen": 0.5})
    frame.values[channels.INDEX["headYaw"]] = np.nan
    try:
        sink.send(frame)
        c = decode_doc(receiver.recv(2048))["curves"]
    finally:
        sink.close()
    assert c["HeadYaw"] == 0.0 and c["JawOpen"] == 0.5


def test_live_daemon_streams_live_link(receiver, tmp_path):
    """A real daemon with a livelink sink: control-set weights and head angles arrive as
    the documented curves, one packet per frame, frame numbers increasing."""
    from faced.testing import DaemonProcess

    port = receiver.getsockname()[1]
    extra = (f'[sinks.unreal]\nkind = "livelink"\ntargets = ["127.0.0.1:{port}"]\nsubject_name = "Face01"\n'
             "[sources.constant]\nweights = { jawOpen = 0.5, mouthPucker = 0.25, headYaw = 20.0, headPitch = 10.0 }\n")
    with DaemonProcess(extra=extra, disable=("idle",), env={"XDG_STATE_HOME": str(tmp_path)}) as daemon:
        deadline = time.monotonic() + 10
        packets = []
        while time.monotonic() < deadline:
            p = decode_doc(receiver.recv(2048))
            packets.append(p)
            c = p["curves"]
            if c["JawOpen"] == 0.5 and c["MouthPucker"] == 0.25:
                break
        daemon.ctl("constant.set", weights={"jawOpen": 0.0, "cheekPuff": 1.0}, replace=True)
        while time.monotonic() < deadline:
            p = decode_doc(receiver.recv(2048))
            packets.append(p)
            if p["curves"]["CheekPuff"] == 1.0 and p["curves"]["JawOpen"] == 0.0:
                break
        health = daemon.ctl("status")["status"]["sinks"]["unreal"]
    first = next(p for p in packets if p["curves"]["JawOpen"] == 0.5 and p["curves"]["MouthPucker"] == 0.25)
    assert first["subject"] == "Face01" and first["count"] == 61
    assert re.fullmatch(r"[0-9A-F]{8}-[0-9A-F]{4}-5[0-9A-F]{3}-[89AB][0-9A-F]{3}-[0-9A-F]{12}", first["device"])
    assert health["device_id"] == first["device"]
    assert first["curves"]["HeadYaw"] == pytest.approx(math.radians(20), abs=1e-6)
    assert first["curves"]["HeadPitch"] == pytest.approx(math.radians(10), abs=1e-6)
    assert packets[-1]["curves"]["CheekPuff"] == 1.0
    frames = [p["frame"] for p in packets]
    assert sum(b < a for a, b in zip(frames, frames[1:])) <= 1  # increasing (one wrap at midnight)
    assert health["counters"]["errors"] == 0 and health["counters"]["frames"] > 0


# --- The app's layout, as readers in the wild slice it -----------------------------------
# The iPhone app sends a 36-character UUID as the device id, and readers written against
# its traffic (JimWest/PyLiveLinkFace and its descendants) read fixed offsets: bytes 0-3
# as a little-endian int (6, because the device id's 4-byte big-endian length follows the
# version byte), bytes 4-40 as '$' + the 36-character UUID ('$' is 0x24 = 36, the low
# byte of that length), the subject name's big-endian length at 41, the name, then
# frame, sub-frame, rate and denominator (big-endian int, float, int, int), the curve
# count byte and 61 big-endian floats.  This reader is written from that description.

def decode_app(packet: bytes) -> dict:
    version = struct.unpack("<i", packet[0:4])[0]
    device = packet[4:41].decode("utf-8")
    (name_len,) = struct.unpack("!i", packet[41:45])
    end = 45 + name_len
    name = packet[45:end].decode("utf-8")
    frame, sub, fps, den, count = struct.unpack("!if2ib", packet[end:end + 17])
    curves = struct.unpack(f"!{count}f", packet[end + 17:])
    return {"version": version, "device": device, "name": name, "frame": frame, "fps": (fps, den),
            "count": count, "curves": curves}


def test_app_layout_reader_reads_the_default_packets(receiver, tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path))
    monkeypatch.delenv("STATE_DIRECTORY", raising=False)
    port = receiver.getsockname()[1]
    sink = open_sink(targets=[f"127.0.0.1:{port}"], subject_name="iPhone")
    try:
        sink.send(make_frame({"jawOpen": 0.5, "headPitch": 20.0, "headYaw": -15.0, "eyeYawLeft": 8.0}))
        got = decode_app(receiver.recv(2048))
    finally:
        sink.close()
    assert got["version"] == 6 and got["device"][0] == "$" and got["count"] == 61
    assert re.fullmatch(r"[0-9A-F]{8}(-[0-9A-F]{4}){3}-[0-9A-F]{12}", got["device"][1:])
    assert got["name"] == "iPhone" and got["fps"] == (60, 1)
    assert got["curves"][17] == 0.5                                  # JawOpen
    # radians, as the app sends (its recorded head pitch runs 0.2 .. 0.5 for a nod)
    assert got["curves"][53] == pytest.approx(math.radians(20.0), abs=1e-6)
    assert got["curves"][52] == pytest.approx(math.radians(-15.0), abs=1e-6)
    assert got["curves"][55] == pytest.approx(math.radians(8.0), abs=1e-6)


def test_device_id_is_stable_per_installation_and_unique_per_sink(tmp_path, monkeypatch):
    from faced.sinks.livelink import installation_device_id

    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path / "a"))
    monkeypatch.delenv("STATE_DIRECTORY", raising=False)
    first = installation_device_id("unreal")
    assert (tmp_path / "a" / "faced" / "livelink-device-id").is_file()
    assert installation_device_id("unreal") == first                 # kept across restarts
    assert installation_device_id("unreal2") != first                # one subject per sink in Unreal
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path / "b"))
    assert installation_device_id("unreal") != first                 # another installation
    monkeypatch.setenv("STATE_DIRECTORY", str(tmp_path / "a" / "faced"))   # systemd's StateDirectory=
    assert installation_device_id("unreal") == first
    assert len(first) == 36


def test_two_sinks_in_one_daemon_get_two_device_ids(tmp_path):
    from faced.testing import DaemonProcess

    socks = []
    for _ in range(2):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", 0))
        s.settimeout(5.0)
        socks.append(s)
    try:
        extra = "".join(f'[sinks.ue{i}]\nkind = "livelink"\ntargets = ["127.0.0.1:{s.getsockname()[1]}"]\n'
                        for i, s in enumerate(socks))
        with DaemonProcess(extra=extra, env={"XDG_STATE_HOME": str(tmp_path)}):
            ids = [decode_app(s.recv(2048))["device"] for s in socks]
    finally:
        for s in socks:
            s.close()
    assert ids[0] != ids[1] and all(len(i) == 37 for i in ids)


def test_names_longer_than_unreals_buffer_are_a_config_error():
    from faced.wire.livelink import MAX_NAMES_BYTES, UNREAL_MAX_PACKET

    assert UNREAL_MAX_PACKET == 1286 and MAX_NAMES_BYTES == 1016
    ok = build(LiveLinkOptions, {"subject_name": "s" * (MAX_NAMES_BYTES - 36)})   # + the 36-char UUID
    assert len(ok.subject_name) == 980
    with pytest.raises(ConfigErrors) as info:
        build(LiveLinkOptions, {"subject_name": "s" * (MAX_NAMES_BYTES - 35)})
    err = info.value.errors[0]
    assert err.path == "subject_name" and "1016" in err.allowed and "1286" in err.allowed
    with pytest.raises(ConfigErrors) as info:
        build(LiveLinkOptions, {"subject_name": "face", "device_id": "d" * 1013})
    assert info.value.errors[0].path == "device_id"
