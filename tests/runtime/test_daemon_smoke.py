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
        with d.subscriber(("frame", "status")) as both:
            # the frames that arrive between two status maps, timed by their own publish times
            statuses, between = [], []
            while len(statuses) < 3:
                got = both.recv(timeout=3.0)
                assert got is not None, d.log()
                topic, body = got
                if topic == "status":
                    statuses.append(body)
                elif len(statuses) >= 1:
                    between.append(body)
            seqs = [f["seq"] for f in between]
            assert seqs == list(range(seqs[0], seqs[0] + len(seqs))), "frames were lost"
            measured = (len(between) - 1) / (between[-1]["t"] - between[0]["t"])
            for st in statuses[1:]:
                assert st["rates"]["frames_hz"] is not None
            reported = sum(st["rates"]["frames_hz"] for st in statuses[1:]) / 2
            assert reported == pytest.approx(measured, rel=0.1), (reported, measured)
            assert statuses[-1]["rates"]["sources_hz"]["external"] == 0
        assert d.stop() == 0
