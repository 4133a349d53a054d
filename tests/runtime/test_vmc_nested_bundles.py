"""A VMC datagram of nested bundles with good and bad values mixed: every message is
counted once, each bad one is refused alone, the good ones (from any depth) are applied
in order by the Apply they precede; a value after the last Apply waits for the next."""

from __future__ import annotations

from faced.testing import DaemonProcess
from faced.wire import osc

BLEND, APPLY, BONE = "/VMC/Ext/Blend/Val", "/VMC/Ext/Blend/Apply", "/VMC/Ext/Bone/Pos"
NAN = float("nan")


def test_nested_bundles_with_bad_values():
    with DaemonProcess(disable=("idle",)) as d, d.subscriber(("frame",)) as sub:
        inner = osc.bundle([osc.message(BLEND, "mouthSmileLeft", NAN), osc.message(BLEND, "eyeBlinkLeft", 0.7),
                            osc.bundle([osc.message(BONE, "Head", 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
                                        osc.message(BLEND, "browInnerUp", 0.3)])])
        d.send_osc(osc.bundle([osc.message(BLEND, "jawOpen", 0.4), inner, osc.message(APPLY),
                               osc.message(BLEND, "jawOpen", 0.9)]))   # pending: no Apply after it
        f = sub.wait_for(lambda fr: abs(fr["weights"]["eyeBlinkLeft"] - 0.7) < 1e-6, timeout=5.0)
        assert f is not None, d.log()[-3000:]
        w = f["weights"]
        assert abs(w["jawOpen"] - 0.4) < 1e-6 and abs(w["browInnerUp"] - 0.3) < 1e-6, w
        assert w["mouthSmileLeft"] == 0.0 and f["head"]["yaw"] == 0.0, f
        c = d.ctl("status")["status"]["counters"]["osc_input"]
        assert (c["datagrams"], c["messages"], c["bad_arguments"]) == (1, 7, 2), c
        # the pending jawOpen 0.9 takes effect with the next datagram's Apply
        d.send_osc(osc.message(APPLY))
        f = sub.wait_for(lambda fr: abs(fr["weights"]["jawOpen"] - 0.9) < 1e-6, timeout=5.0)
        assert f is not None and abs(f["weights"]["eyeBlinkLeft"] - 0.7) < 1e-6, d.log()[-3000:]
