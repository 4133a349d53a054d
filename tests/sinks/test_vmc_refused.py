"""A VMC target nobody listens on: the connected UDP socket reports the ICMP port
unreachable of one datagram on the next send.  That is counted as ``refused``, and the frame
of that send still goes out, so a receiver that starts late gets every frame from then on."""

from __future__ import annotations

import socket
import time


from faced.sinks.vmc import VmcOptions, VmcSink
from support.frames import jaw_frame as frame
from support.wait import until


def test_a_refused_send_is_counted_and_the_frame_still_reaches_a_late_receiver():
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()                                  # nobody listens on the port now
    sink = VmcSink("vmc", VmcOptions(targets=[f"127.0.0.1:{port}"]))
    sink.open()
    rx = None
    try:
        sink.send(frame(1))                        # its ICMP port unreachable arrives at once on loopback
        # a second send meets the pending error: counted; on its retry the error is clear
        assert until(lambda: (sink.send(frame(2)), sink.health()["counters"].get("refused", 0))[1] >= 1, 5.0, 0.01)
        sink.send(frame(3))                        # unheard: its port unreachable is pending now
        time.sleep(0.05)                           # (on loopback it is queued at once; a margin)
        rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        rx.bind(("127.0.0.1", port))
        rx.settimeout(2.0)
        refused = sink.health()["counters"]["refused"]
        sink.send(frame(4))                        # meets the pending error of frame 3, then is sent again
        data = rx.recv(65536)
        assert b"/VMC/Ext/Blend/Val" in data
        assert sink.health()["counters"]["refused"] == refused + 1
        counters = sink.health()["counters"]
        assert counters.get("dropped", 0) == 0 and counters["frames"] >= 4
    finally:
        sink.close()
        if rx is not None:
            rx.close()
