"""A real daemon on free ports: frames arrive, control requests change them."""

import pytest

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
            with d.subscriber(("status",)) as ssub:
                st1 = ssub.next_status(timeout=3.0)
                st2 = ssub.next_status(timeout=3.0)
            # the measured rate is the frames published between two status maps over the time between them
            expect = (st2["seq"] - st1["seq"]) / (st2["uptime_s"] - st1["uptime_s"])
            assert st2["rates"]["frames_hz"] == pytest.approx(expect, rel=0.05)
            assert st2["rates"]["sources_hz"]["external"] == 0
        assert d.stop() == 0
