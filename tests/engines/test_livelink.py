"""The livelink sink, checked byte by byte against protocol/livelink.md.

The decoder here is written from the layout document alone (offsets and types in its
table); it does not call faced.wire.livelink.  Packets travel over real UDP on loopback.
"""

from __future__ import annotations

import math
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


def test_live_daemon_streams_live_link(receiver):
    """A real daemon with a livelink sink: control-set weights and head angles arrive as
    the documented curves, one packet per frame, frame numbers increasing."""
    from faced.testing import DaemonProcess

    port = receiver.getsockname()[1]
    extra = (f'[sinks.unreal]\nkind = "livelink"\ntargets = ["127.0.0.1:{port}"]\nsubject_name = "Face01"\n'
             "[sources.constant]\nweights = { jawOpen = 0.5, mouthPucker = 0.25, headYaw = 20.0, headPitch = 10.0 }\n")
    with DaemonProcess(extra=extra, disable=("idle",)) as daemon:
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
    assert first["subject"] == "Face01" and first["device"] == "faced" and first["count"] == 61
    assert first["curves"]["HeadYaw"] == pytest.approx(math.radians(20), abs=1e-6)
    assert first["curves"]["HeadPitch"] == pytest.approx(math.radians(10), abs=1e-6)
    assert packets[-1]["curves"]["CheekPuff"] == 1.0
    frames = [p["frame"] for p in packets]
    assert sum(b < a for a, b in zip(frames, frames[1:])) <= 1  # increasing (one wrap at midnight)
    assert health["counters"]["errors"] == 0 and health["counters"]["frames"] > 0
