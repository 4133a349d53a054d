"""The rig source on its own: the conformance suite, points from commands and from HID
reports through the seam, modes, buttons, bad reports and editing."""

from __future__ import annotations

import pytest

from faced import channels
from faced.core.rig import load_rig
from faced.errors import ControlError
from faced.schema import build
from faced.sources.rig import RigOptions, RigSource
from faced.testing import check_source


def make(**opts) -> RigSource:
    opts.setdefault("gamepad", "none")
    src = RigSource("rig", build(RigOptions, opts))
    src.start()
    return src


def hexr(b: bytes) -> str:
    return b.hex(" ")


def test_conformance_suite():
    check_source(RigSource, build(RigOptions, {"gamepad": "none"}))
    check_source(RigSource, build(RigOptions, {"gamepad": "none", "rig": "chewing", "method": "exact"}))


def test_starts_at_neutral_with_a_full_arkit_face():
    src = make()
    s = src.sample(1.0)
    assert s.mask[: channels.N_ARKIT].all() and not s.mask[channels.N_ARKIT:].any()
    assert not s.values.any()
    assert s.extra["point"] == [0.0, 0.0] and s.extra["influence"] == {"neutral": 1.0}
    h = src.health()
    assert h["state"] == "ok" and h["rig"] == "emotions" and h["influence"] == {"neutral": 1.0}


def test_point_command_in_every_spelling_matches_the_rig():
    src = make()
    rig = load_rig("emotions")
    for name, args in (("rig.point", {"x": 0.6, "y": 0.2}), ("point", {"args": [0.6, 0.2]}),
                       ("rig.point", {"point": [0.6, 0.2]})):
        out = src.command(name, args)
        assert out["point"] == [0.6, 0.2]
        s = src.sample(2.0)
        expected, _ = rig.evaluate(0.6, 0.2)
        assert s.values == pytest.approx(expected)
        assert s.extra["influence"]["happy"] > 0.3
        src.command("rig.neutral", {})
    out = src.command("rig.point", {"x": 5, "y": -5})      # clamped into the domain
    assert out["point"] == [1.0, -1.0]
    with pytest.raises(ControlError, match="two numbers"):
        src.command("rig.point", {"x": "left"})


def test_ds4_reports_move_the_point_and_it_springs_back(reports):
    src = make(dead_zone=0.1, curve=1.0, outer=1.0)
    out = src.command("rig.hid_report", {"hex": hexr(reports.ds4_usb(lx=255)), "profile": "dualshock4"})
    assert out["accepted"] and out["point"][0] == pytest.approx(1.0, abs=1e-3)
    s = src.sample(1.0)
    assert s.extra["influence"].get("happy", 0) > 0.5
    assert s.values[channels.INDEX["mouthSmileLeft"]] > 0.4
    # stick pushed up (HID y = 0): arousal up, towards surprised
    out = src.command("rig.hid_report", {"hex": hexr(reports.ds4_usb(ly=0)), "profile": "dualshock4"})
    assert out["point"][1] == pytest.approx(1.0, abs=1e-3)
    # released (0x80 centre): back to neutral
    src.command("rig.hid_report", {"hex": hexr(reports.ds4_usb()), "profile": "dualshock4"})
    assert src.sample(2.0).extra["point"] == [0.0, 0.0]
    assert src.health()["counters"]["reports"] == 3


def test_a_centred_stick_does_not_undo_a_commanded_point(reports):
    src = make()
    src.command("rig.point", {"x": -0.5, "y": 0.5})
    src.command("rig.hid_report", {"hex": hexr(reports.ds4_usb()), "profile": "dualshock4"})
    assert src.sample(1.0).extra["point"] == [-0.5, 0.5]


def test_latched_mode_integrates_over_ticks_and_stays(reports):
    src = make(stick_mode="latched", speed=1.0, dead_zone=0.1, curve=1.0, outer=1.0)
    src.sample(10.0)
    src.command("rig.hid_report", {"hex": hexr(reports.ds4_usb(lx=255)), "profile": "dualshock4"})
    for k in range(1, 11):
        src.sample(10.0 + k * 0.05)                 # 0.5 s at full deflection, speed 1
    assert src.sample(10.5).extra["point"][0] == pytest.approx(0.5, abs=1e-6)
    src.command("rig.hid_report", {"hex": hexr(reports.ds4_usb()), "profile": "dualshock4"})
    src.sample(11.0)
    assert src.sample(12.0).extra["point"][0] == pytest.approx(0.5, abs=1e-6)


def test_bluetooth_and_other_profiles_through_the_seam(reports):
    src = make(dead_zone=0.1, curve=1.0, outer=1.0)
    for profile, report in (("dualshock4", reports.ds4_bt(lx=0)), ("dualsense", reports.dualsense_bt(lx=0)),
                            ("dualsense", reports.dualsense_usb(lx=0)), ("xbox-bt", reports.xbox_bt(lx=0)),
                            ("switch-pro", reports.switch_full(lx=2048 - 1600))):
        out = src.command("rig.hid_report", {"hex": hexr(report), "profile": profile})
        assert out["accepted"], (profile, out)
        assert out["point"][0] == pytest.approx(-1.0, abs=1e-3), profile
        src.command("rig.neutral", {})


def test_bad_reports_are_ignored_and_counted(reports):
    src = make()
    src.command("rig.point", {"x": 0.3, "y": 0.3})
    bad_crc = bytearray(reports.ds4_bt(lx=0))
    bad_crc[10] ^= 0x55
    cases = [(b"\x01\x80\x80", "reports_short"), (bytes([0x42]) + bytes(63), "reports_unknown_id"),
             (bytes(bad_crc), "reports_bad_crc")]
    for raw, counter in cases:
        out = src.command("rig.hid_report", {"hex": hexr(raw), "profile": "dualshock4"})
        assert out == {"accepted": False, "reason": counter}
    c = src.health()["counters"]
    assert c["reports_short"] == 1 and c["reports_unknown_id"] == 1 and c["reports_bad_crc"] == 1
    assert src.sample(1.0).extra["point"] == [0.3, 0.3]          # nothing moved
    with pytest.raises(ControlError, match="hex"):
        src.command("rig.hid_report", {"hex": "zz top", "profile": "dualshock4"})
    with pytest.raises(ControlError, match="unknown gamepad profile"):
        src.command("rig.hid_report", {"hex": "01", "profile": "atari"})
    # without a profile and without an attached pad there is no decoder: counted too
    assert src.command("rig.hid_report", {"hex": "01 80"}) == {"accepted": False, "reason": "reports_no_decoder"}


def test_generic_pad_through_the_seam_with_its_descriptor(descriptors, reports):
    src = make(dead_zone=0.1, curve=1.0, outer=1.0)
    desc = descriptors["PS4ControllerUSB"].hex()
    out = src.command("rig.hid_report", {"hex": hexr(reports.ds4_usb(lx=0, ly=0)), "profile": "generic",
                                         "descriptor": desc})
    assert out["accepted"] and out["point"][0] == pytest.approx(-0.7071, abs=1e-3)
    assert out["point"][1] == pytest.approx(0.7071, abs=1e-3)
    assert "angry" in out["influence"] and out["influence"]["angry"] > 0.3


def test_buttons_switch_rigs_and_hold_expressions(reports):
    src = make()
    hold = reports.ds4_usb(face=0x20)           # cross = south: hold "happy" (default map)
    out = src.command("rig.hid_report", {"hex": hexr(hold), "profile": "dualshock4"})
    s = src.sample(1.0)
    assert s.extra["hold"] == "happy" and s.extra["influence"] == {"happy": 1.0}
    assert out["hold"] == "happy"
    src.command("rig.hid_report", {"hex": hexr(reports.ds4_usb()), "profile": "dualshock4"})
    assert src.sample(2.0).extra["influence"] == {"neutral": 1.0}
    # R1 (byte 6 bit 1): next rig
    src.command("rig.hid_report", {"hex": hexr(reports.ds4_usb(b1=0x02)), "profile": "dualshock4"})
    assert src.sample(3.0).extra["rig"] == "chewing"
    src.command("rig.hid_report", {"hex": hexr(reports.ds4_usb()), "profile": "dualshock4"})
    src.command("rig.hid_report", {"hex": hexr(reports.ds4_usb(b1=0x02)), "profile": "dualshock4"})
    assert src.sample(4.0).extra["rig"] == "emotions"
    # calibrate (share) has no runtime here: counted as a failed action, nothing breaks
    src.command("rig.hid_report", {"hex": hexr(reports.ds4_usb(b1=0x10)), "profile": "dualshock4"})
    assert src.health()["counters"]["action_errors"] == 1


def test_switch_and_editing_commands():
    src = make(rig="chewing")
    assert src.command("rig.switch", {"name": "emotions"})["rig"] == "emotions"
    with pytest.raises(ControlError, match="a rig name"):
        src.command("rig.switch", {"name": "nosuch"})
    src.command("rig.expression.add", {"name": "wink", "position": [0.5, -0.2],
                                       "weights": {"eyeBlinkLeft": 1.0}})
    s = src.command("rig.point", {"x": 0.5, "y": -0.2})
    assert s["influence"]["wink"] == pytest.approx(1.0, abs=0.05)
    src.command("rig.expression.move", {"name": "wink", "x": -0.5, "y": -0.2})
    assert src.command("rig.state", {})["expressions"]["wink"] == [-0.5, -0.2]
    src.command("rig.expression.remove", {"name": "wink"})
    assert "wink" not in src.command("rig.state", {})["expressions"]
    with pytest.raises(ControlError, match="jawOpn"):
        src.command("rig.expression.add", {"name": "x", "position": [0.1, 0.1], "weights": {"jawOpn": 1}})
    with pytest.raises(ControlError, match="0 .. 1"):
        src.command("rig.expression.add", {"name": "x", "position": [0.1, 0.1], "weights": {"jawOpen": 3}})
    with pytest.raises(ControlError, match="has no command"):
        src.command("rig.fly", {})
    assert set(src.command("rig.rigs", {})["rigs"]) >= {"emotions", "chewing"}


def test_disconnect_holds_or_returns_to_neutral():
    for policy, expected in (("hold", [0.4, 0.4]), ("neutral", [0.0, 0.0])):
        src = make(on_disconnect=policy)
        src.command("rig.point", {"x": 0.4, "y": 0.4})
        src._on_detach("pad unplugged")
        assert src.sample(1.0).extra["point"] == expected
        assert src.health()["state"] == "waiting" and "unplugged" in src.health()["message"]


def test_options_are_checked():
    with pytest.raises(Exception, match="gamepad selector"):
        build(RigOptions, {"gamepad": "the blue one"})
    with pytest.raises(Exception, match="buttons.jump"):
        build(RigOptions, {"buttons": {"jump": {"cmd": "rig.neutral"}}})
    with pytest.raises(Exception, match="cmd"):
        build(RigOptions, {"buttons": {"r1": {"name": "x"}}})
    assert build(RigOptions, {"buttons": {"b7": {"cmd": "rig.neutral"}, "triangle": {"cmd": "calibrate"}}})
    with pytest.raises(Exception, match="rigs\\[1\\].*a rig name"):
        build(RigOptions, {"rigs": ["emotions", "nosuch"]})


def test_config_errors_name_the_rig_file_and_key(tmp_path):
    from faced import config
    from faced.errors import ConfigErrors

    bad = tmp_path / "bad.toml"
    bad.write_text("[expressions.a]\nposition=[0,0]\nweights={jawOpen=2}\n")
    with pytest.raises(ConfigErrors) as info:
        config.load(user={"sources": {"rig": {"rig": str(bad)}}})
    text = str(info.value)
    assert "sources.rig.rig" in text and str(bad) in text and "expressions.a.weights.jawOpen" in text
    with pytest.raises(ConfigErrors, match="sources.rig.gamepad: got 'blue'"):
        config.load(user={"sources": {"rig": {"gamepad": "blue"}}})
    # a rig file broken after start: the source reports it and the daemon goes on
    good = tmp_path / "good.toml"
    good.write_text("[expressions.a]\nposition=[0,0]\nweights={jawOpen=0.5}\n")
    src = RigSource("rig", build(RigOptions, {"gamepad": "none", "rig": str(good)}))
    good.write_text("[expressions.a]\nposition=[0,0]\nweights={jawOpen=2}\n")
    src.start()
    try:
        assert src.health()["state"] == "error" and "expressions.a.weights.jawOpen" in src.health()["message"]
        assert src.sample(100.0) is None                  # a broken rig drives nothing
        assert src.health()["counters"]["errors"] == 1
    finally:
        src.stop()
    assert src.health()["state"] == "stopped"


def test_waiting_without_a_gamepad_with_the_real_hidapi():
    import time

    src = RigSource("rig", build(RigOptions, {"gamepad": "auto", "poll_s": 0.05}))
    src.start()
    try:
        deadline = time.monotonic() + 5
        while "no gamepad found" not in src.health()["message"] and time.monotonic() < deadline:
            time.sleep(0.02)
        h = src.health()
        assert h["state"] == "waiting" and "no gamepad found" in h["message"]
        assert src.sample(1.0).extra["influence"] == {"neutral": 1.0}   # still a base face
        src.command("rig.point", {"x": 0.9, "y": 0.2})                     # and steerable
        assert src.sample(2.0).extra["influence"]["happy"] > 0.5
    finally:
        src.stop()
