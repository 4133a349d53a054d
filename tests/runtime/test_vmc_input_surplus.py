"""VMC input follows the spec's rule: surplus arguments of Blend/Val and Bone/Pos are
ignored (the message still counts), wrong types are still rejected.  Packets are built
with python-osc and sent to a running daemon."""

from __future__ import annotations

from pythonosc.osc_bundle_builder import IMMEDIATELY, OscBundleBuilder
from pythonosc.osc_message_builder import OscMessageBuilder

from faced.testing import DaemonProcess


def msg(address: str, *typed):
    b = OscMessageBuilder(address)
    for value, tag in typed:
        b.add_arg(value, tag)
    return b.build()


def bundle(*messages) -> bytes:
    bb = OscBundleBuilder(IMMEDIATELY)
    for m in messages:
        bb.add_content(m)
    return bb.build().dgram


def test_surplus_arguments_are_ignored_and_wrong_types_rejected():
    q = (0.0, 0.258819, 0.0, 0.9659258)   # Unity frame: yaw -30 in glTF terms
    with DaemonProcess(disable=("idle",)) as d, d.subscriber(("frame",)) as sub:
        d.send_osc(bundle(
            msg("/VMC/Ext/Blend/Val", ("jawOpen", "s"), (0.625, "f"), ("extra", "s"), (7, "i")),
            msg("/VMC/Ext/Bone/Pos", ("Head", "s"), *((v, "f") for v in (0.0, 0.1, 0.0, *q)), (1.0, "f"), ("x", "s")),
            msg("/VMC/Ext/Blend/Apply")))
        f = sub.wait_for(lambda fr: abs(fr["weights"]["jawOpen"] - 0.625) < 1e-6, timeout=5.0)
        assert f is not None, d.log()
        assert abs(f["head"]["yaw"] + 30.0) < 0.01, f["head"]
        status = d.ctl("status")["status"]["counters"]["osc_input"]
        assert status.get("bad_arguments", 0) == 0, status

        d.send_osc(bundle(
            msg("/VMC/Ext/Blend/Val", ("jawOpen", "s"), ("0.9", "s")),                      # value is a string
            msg("/VMC/Ext/Bone/Pos", ("Head", "s"), *((0.0, "f"),) * 6, ("w", "s")),        # 6 floats then a string
            msg("/VMC/Ext/Blend/Val", (5, "i"), (0.5, "f"), (0.5, "f")),                    # name is an int
            msg("/VMC/Ext/Blend/Apply")))
        for _ in range(200):
            c = d.ctl("status")["status"]["counters"]["osc_input"]
            if c.get("bad_arguments", 0) >= 3:
                break
        assert c["bad_arguments"] == 3, c
        fr = sub.next_frame(timeout=1.0)
        assert abs(fr["weights"]["jawOpen"] - 0.625) < 1e-6      # the bad value did not land
        assert "expected arguments (s name, f value)" in d.log()
