"""End to end: a real ``faced run`` process; HID reports fed through the seam
(``rig.hid_report``) and OSC ``/faced/rig/point`` move the published expression."""

from __future__ import annotations

import pytest
from pythonosc.osc_message_builder import OscMessageBuilder

from faced import channels
from faced.core.rig import load_rig
from faced.testing import DaemonProcess

pytestmark = pytest.mark.slow

RIG = """
[sources.rig]
gamepad = "none"
dead_zone = 0.1
outer = 1.0
curve = 1.0
buttons = { north = { cmd = "source.disable", name = "constant" }, r1 = { cmd = "rig.switch", name = "next" } }

[sources.constant]
weights = { tongueOut = 0.5 }
"""


def _ds4(lx=128, ly=128, face=0, b1=0) -> str:
    """A DualShock 4 USB input report (REFERENCES.md 9) as hex."""
    r = bytearray(64)
    r[0] = 0x01
    r[1:10] = bytes([lx, ly, 128, 128, 8 | face, b1, 0, 0, 0])
    return r.hex()


def _close(frame, expected, names) -> bool:
    return all(abs(frame["weights"][n] - expected[n]) < 1e-6 for n in names)


def test_reports_and_osc_move_the_published_expression():
    rig = load_rig("emotions")
    with DaemonProcess(extra=RIG, disable=("idle",)) as d:
        with d.subscriber(topics=("frame",)) as sub:
            # at rest: neutral, the rig drives the base face
            f = sub.wait_for(lambda f: "rig" in f.get("extra", {}), timeout=5)
            assert f is not None and f["extra"]["rig"]["influence"] == {"neutral": 1.0}
            assert f["weights"]["mouthSmileLeft"] == 0.0

            # stick hard right (valence +): the published face follows the rig at that point
            reply = d.ctl("rig.hid_report", hex=_ds4(lx=255), profile="dualshock4")
            assert reply["ok"] and reply["result"]["accepted"], reply
            px, py = reply["result"]["point"]
            values = dict(zip(channels.CHANNEL_NAMES, rig.evaluate(px, py)[0]))
            names = ("mouthSmileLeft", "mouthSmileRight", "cheekSquintLeft", "browDownLeft")
            f = sub.wait_for(lambda f: _close(f, values, names), timeout=5)
            assert f is not None, "the frame never showed the rig's blend at the stick point"
            assert f["weights"]["mouthSmileLeft"] > 0.5
            assert f["extra"]["rig"]["point"] == [round(px, 4), round(py, 4)]
            assert f["weights"]["tongueOut"] == pytest.approx(0.5)        # the constant layer is on top

            # released: springs back to neutral
            d.ctl("rig.hid_report", hex=_ds4(), profile="dualshock4")
            assert sub.wait_for(lambda f: f["weights"]["mouthSmileLeft"] == 0.0, timeout=5) is not None

            # OSC /faced/rig/point f f, as a VMC tool would send it
            b = OscMessageBuilder("/faced/rig/point")
            b.add_arg(-0.76, "f")
            b.add_arg(0.64, "f")
            d.send_osc(b.build().dgram)
            f = sub.wait_for(lambda f: f.get("extra", {}).get("rig", {}).get("influence", {}).get("angry", 0) > 0.99,
                             timeout=5)
            assert f is not None and f["weights"]["browDownLeft"] == pytest.approx(0.9, abs=1e-3)

            # a button mapped to a control request: triangle disables the constant source
            d.ctl("rig.hid_report", hex=_ds4(face=0x80), profile="dualshock4")
            assert sub.wait_for(lambda f: f["weights"]["tongueOut"] < 1e-6, timeout=5) is not None
            d.ctl("rig.hid_report", hex=_ds4(), profile="dualshock4")

            # R1 switches to the chewing rig
            d.ctl("rig.hid_report", hex=_ds4(b1=0x02), profile="dualshock4")
            assert sub.wait_for(lambda f: f.get("extra", {}).get("rig", {}).get("rig") == "chewing",
                                timeout=5) is not None

        # bad reports: ignored, counted, the daemon goes on
        assert d.ctl("rig.hid_report", hex="01 02", profile="dualshock4")["result"] == \
            {"accepted": False, "reason": "reports_short"}
        assert d.ctl("rig.hid_report", hex="7f" + "00" * 63, profile="dualshock4")["result"]["reason"] == \
            "reports_unknown_id"
        assert not d.ctl("rig.hid_report", hex="not hex", profile="dualshock4")["ok"]
        st = d.ctl("status")["status"]["sources"]
        rig_status = st["rig"]
        assert rig_status["counters"]["reports_short"] == 1 and rig_status["counters"]["reports_unknown_id"] == 1
        assert rig_status["rig"] == "chewing" and "point" in rig_status and "influence" in rig_status
        assert st["constant"]["enabled"] is False
        assert d.proc.poll() is None


def test_status_shows_point_and_influence_and_state_command():
    with DaemonProcess(extra=RIG, disable=("idle",)) as d:
        d.ctl("rig.point", x=0.5, y=0.5)
        with d.subscriber(topics=("status",)) as sub:
            st = None
            for _ in range(20):
                st = sub.next_status(timeout=3)
                if st and st["sources"]["rig"]["point"] == [0.5, 0.5]:
                    break
            rig = st["sources"]["rig"]
            assert rig["point"] == [0.5, 0.5] and abs(sum(rig["influence"].values()) - 1) < 1e-3
            assert rig["state"] == "ok"
        state = d.ctl("rig.state")["result"]
        assert state["rig"] == "emotions" and state["expressions"]["neutral"] == [0.0, 0.0]
        add = d.ctl("rig.expression.add", name="smirk", position=[0.3, 0.3], weights={"mouthSmileLeft": 1.0})
        assert add["ok"], add
        assert d.ctl("rig.point", x=0.3, y=0.3)["result"]["influence"]["smirk"] > 0.95
        bad = d.ctl("rig.expression.add", name="oops", position=[0.2, 0.2], weights={"mouthSmil": 1.0})
        assert not bad["ok"] and "mouthSmil" in bad["error"]


def test_faced_ctl_rig_point_and_switch():
    import json
    import subprocess
    import sys

    with DaemonProcess(extra=RIG, disable=("idle",)) as d:
        def ctl(*args: str) -> dict:
            out = subprocess.run([sys.executable, "-m", "faced", "ctl", "--endpoint", d.control_endpoint, *args],
                                 capture_output=True, text=True, timeout=30)
            assert out.returncode == 0, out.stderr
            return json.loads(out.stdout)

        r = ctl("rig", "point", "0.95", "0.23")
        assert r["ok"] and r["result"]["influence"]["happy"] == 1.0
        r = ctl("rig", "switch", "chewing")
        assert r["ok"] and r["result"]["rig"] == "chewing" and r["result"]["point"] == [0.0, 0.0]
        with d.subscriber(topics=("frame",)) as sub:
            r = ctl("rig", "point", "0", "-1")
            assert r["result"]["influence"]["open"] == 1.0
            assert sub.wait_for(lambda f: abs(f["weights"]["jawOpen"] - 0.8) < 1e-6, timeout=5) is not None
