"""One bad value in a VMC bundle (a NaN weight, a float32 overflow, a zero or non-finite
Head quaternion) is refused alone: the bundle's other values and its Apply still take
effect, the refusal is counted and says what was wrong."""

from __future__ import annotations

import math

import pytest

from faced.testing import DaemonProcess
from faced.wire import osc

BLEND, APPLY, BONE = "/VMC/Ext/Blend/Val", "/VMC/Ext/Blend/Apply", "/VMC/Ext/Bone/Pos"
NAN, INF = float("nan"), float("inf")


def _status(d):
    return d.ctl("status")["status"]


@pytest.mark.parametrize("bad, message", [
    (osc.message(BLEND, "mouthSmileLeft", NAN), "/VMC/Ext/Blend/Val: 'mouthSmileLeft': got nan; allowed: a finite"),
    (osc.message(BLEND, "mouthSmileLeft", -INF), "/VMC/Ext/Blend/Val: 'mouthSmileLeft': got -inf; allowed: a finite"),
    (osc.message(BONE, "Head", 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0), "/VMC/Ext/Bone/Pos: 'Head': got the quaternion"),
    (osc.message(BONE, "Head", 0.0, 0.0, 0.0, NAN, 0.0, 0.0, 1.0), "/VMC/Ext/Bone/Pos: 'Head': got the quaternion"),
], ids=["nan", "-inf", "zero-quaternion", "nan-quaternion"])
def test_a_bad_value_drops_only_its_message(bad, message):
    with DaemonProcess(disable=("idle",)) as d, d.subscriber(("frame",)) as sub:
        d.send_osc(osc.bundle([osc.message(BLEND, "jawOpen", 0.6), bad, osc.message(APPLY)]))
        f = sub.wait_for(lambda fr: abs(fr["weights"]["jawOpen"] - 0.6) < 1e-6, timeout=5.0)
        assert f is not None, d.log()[-3000:]
        assert all(math.isfinite(v) for v in f["weights"].values())
        assert f["head"]["yaw"] == 0.0 and f["head"]["pitch"] == 0.0
        c = _status(d)["counters"]["osc_input"]
        assert c["bad_arguments"] == 1, c
        assert message in d.log(), d.log()[-3000:]


def test_out_of_range_values_are_clamped_and_a_long_quaternion_normalised():
    with DaemonProcess(disable=("idle",)) as d, d.subscriber(("frame",)) as sub:
        # float32's largest (3.4e38) and a Head quaternion of length 1e30 (a 90 degree yaw)
        big = 1e30 * math.sqrt(0.5)
        d.send_osc(osc.bundle([osc.message(BLEND, "jawOpen", 3.4e38), osc.message(BLEND, "mouthSmileLeft", -3.4e38),
                               osc.message(BONE, "Head", 0.0, 0.0, 0.0, 0.0, big, 0.0, big),
                               osc.message(APPLY)]))
        f = sub.wait_for(lambda fr: fr["weights"]["jawOpen"] == 1.0, timeout=5.0)
        assert f is not None, d.log()[-3000:]
        f = sub.wait_for(lambda fr: abs(abs(fr["head"]["yaw"]) - 90.0) < 1e-3, timeout=5.0)
        assert f is not None and f["weights"]["mouthSmileLeft"] == 0.0, (f, d.log()[-3000:])
        c = _status(d)["counters"]["osc_input"]
        assert c.get("bad_arguments", 0) == 0, c
