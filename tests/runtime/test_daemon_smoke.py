"""A real daemon on free ports: frames arrive, control requests change them."""

from faced.testing import DaemonProcess


def test_daemon_publishes_and_obeys_control():
    with DaemonProcess(disable=("idle",)) as d:
        with d.subscriber(topics=("frame",)) as sub:
            f = sub.next_frame(timeout=2.0)
            assert f is not None and f["v"] == 1 and len(f["weights"]) == 52
            r = d.ctl("constant.set", weights={"jawOpen": 0.75})
            assert r["ok"], r
            f = sub.wait_for(lambda fr: abs(fr["weights"]["jawOpen"] - 0.75) < 1e-6, timeout=3.0)
            assert f is not None, d.log()
            assert f["sources"]["regions"]["jaw"] == "constant"
        assert d.stop() == 0
