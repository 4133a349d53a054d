"""SIGHUP reloads the config file: a sink added in the file starts sending, a sink
removed from it stops, and a new rate_hz changes the published rate; sinks that did not
change keep their subscribers."""

from __future__ import annotations

import signal
import statistics

import pytest

from faced.testing import DaemonProcess, UdpReceiver, ZmqReceiver, decode_livelink

CONSTANT = "[sources.constant]\nfade_ms = 0\nweights = { jawOpen = 0.625 }\n"


def intervals(sub, n: int) -> float:
    """The median interval between the publish times of ``n`` consecutive frames."""
    frames = [sub.next_frame(timeout=3.0) for _ in range(n)]
    assert all(f is not None for f in frames)
    ts = [f["t"] for f in frames]
    return statistics.median(b - a for a, b in zip(ts, ts[1:]))


def test_sighup_adds_and_removes_sinks_and_changes_the_rate():
    with UdpReceiver(decode_livelink) as unreal, ZmqReceiver() as second:
        first = f'[sinks.unreal]\nkind = "livelink"\ntargets = ["{unreal.target}"]\n'
        with DaemonProcess(extra=CONSTANT + first, rate_hz=30.0, disable=("idle",)) as d, \
                d.subscriber(("frame",)) as sub:
            got = unreal.frames(5.0)
            assert got and got[-1]["jawOpen"] == 0.625, got[-1:]
            assert intervals(sub, 16) == pytest.approx(1 / 30, rel=0.25)
            assert set(d.ctl("status")["status"]["sinks"]) == {"zmq", "vmc", "unreal"}

            # the file now has no 'unreal' sink, a second ZeroMQ sink, and 60 Hz
            d.extra = CONSTANT + f'[sinks.second]\nkind = "zmq"\nendpoints = ["{second.endpoint}"]\n'
            d.rate_hz = 60.0
            d.config_path.write_text(d.config_text())
            d.signal(signal.SIGHUP)
            assert second.frames(10.0), d.log()            # the added sink publishes
            st = d.ctl("status")["status"]
            assert set(st["sinks"]) == {"zmq", "vmc", "second"} and st["rate_hz"] == 60.0, st["sinks"]
            assert st["counters"]["engine"]["reloads"] == 1
            unreal.frames(0.5)                             # what was sent before the reload
            assert unreal.frames(1.0) == []                # the removed sink is silent
            sub.drain()
            assert intervals(sub, 31) == pytest.approx(1 / 60, rel=0.25)
            f = second.frames(1.0)
            assert f and f[-1]["jawOpen"] == 0.625
            # the unchanged zmq sink kept this subscriber across the reload (no new connect)
            assert sub.next_frame(timeout=2.0)["weights"]["jawOpen"] == 0.625
            assert d.stop() == 0
