"""A refused ``external.vmc`` request changes nothing: a blend value before the bad op is
not left pending for the next Apply."""

from faced.testing import DaemonProcess


def test_a_refused_vmc_request_leaves_nothing_pending():
    with DaemonProcess(disable=("idle",)) as d, d.subscriber(("frame",)) as sub:
        reply = d.ctl("external.vmc", ops=[["blend", "jawOpen", 0.45], ["bone", "Head", 0, 0, 0, 0], ["apply"]])
        assert not reply["ok"] and "ops[1]: bone 'Head': the quaternion (0, 0, 0, 0)" in reply["error"], reply
        reply = d.ctl("external.vmc", ops=[["blend", "jawOpen", 0.5], ["blend", 3, 1.0]])
        assert not reply["ok"] and "ops[1]: got ['blend', 3, 1.0]" in reply["error"], reply
        # 'name' picking the source itself (protocol/README) is no unknown key
        assert d.ctl("external.vmc", name="external", ops=[["blend", "mouthSmileLeft", 0.25], ["apply"]])["ok"]
        assert "got keys ['name', 'ops']" in d.ctl("external.vmc", name="face", ops=[])["error"]
        f = sub.wait_for(lambda fr: abs(fr["weights"]["mouthSmileLeft"] - 0.25) < 1e-6, timeout=5.0)
        assert f is not None, d.log()[-3000:]
        assert f["weights"]["jawOpen"] == 0.0, f["weights"]
