"""SIGHUP reloads the config file: a sink added in the file starts sending, a sink
removed from it stops, and a new rate_hz changes the published rate; sinks that did not
change keep their subscribers."""

from __future__ import annotations

import signal
import time

import pytest

from faced.testing import DaemonProcess, UdpReceiver, ZmqReceiver, decode_livelink

CONSTANT = "[sources.constant]\nfade_ms = 0\nweights = { jawOpen = 0.625 }\n"


def scheduled_rate(d, seconds: float = 2.0) -> float:
    """Tick slots per second between two status maps: every slot of the drift-free
    schedule is either a published frame (seq) or a counted missed tick, so this is the
    rate the loop runs at even when a loaded machine makes it skip ticks."""
    def snap():
        st = d.ctl("status")["status"]
        return st["uptime_s"], st["seq"] + st["tick"]["missed"]
    t1, k1 = snap()
    time.sleep(seconds)
    t2, k2 = snap()
    return (k2 - k1) / (t2 - t1)


def test_sighup_adds_and_removes_sinks_and_changes_the_rate():
    with UdpReceiver(decode_livelink) as unreal, ZmqReceiver() as second:
        first = f'[sinks.unreal]\nkind = "livelink"\ntargets = ["{unreal.target}"]\n'
        with DaemonProcess(extra=CONSTANT + first, rate_hz=30.0, disable=("idle",)) as d, \
                d.subscriber(("frame",)) as sub:
            got = unreal.frames(5.0)
            assert got and got[-1]["jawOpen"] == 0.625, got[-1:]
            assert scheduled_rate(d) == pytest.approx(30.0, rel=0.1)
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
            assert scheduled_rate(d) == pytest.approx(60.0, rel=0.1)
            f = second.frames(1.0)
            assert f and f[-1]["jawOpen"] == 0.625
            # the unchanged zmq sink kept this subscriber across the reload (no new connect)
            assert sub.next_frame(timeout=2.0)["weights"]["jawOpen"] == 0.625
            assert d.stop() == 0
