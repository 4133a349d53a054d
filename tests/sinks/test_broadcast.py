"""The VMC sink aimed at a broadcast address (192.168.1.255:39539 reaches every VMC receiver on
that LAN) may send there: the kernel refuses a broadcast datagram with "Permission denied"
unless the socket asks for it (SO_BROADCAST).  On loopback 127.255.255.255 is the broadcast
address of lo, and liblo's oscdump, listening on every address, receives what is sent there."""

from __future__ import annotations

import socket

import pytest

from faced.sinks.vmc import VmcOptions, VmcSink
from faced.testing import OscdumpReceiver
from support.frames import jaw_frame as frame
from support.wait import until

BROADCAST = "127.255.255.255"


def test_the_kernel_refuses_a_broadcast_without_asking():
    """The premise: a plain UDP socket may not send to lo's broadcast address."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        with pytest.raises(PermissionError):
            s.sendto(b"x", (BROADCAST, 9))
    finally:
        s.close()


def test_a_vmc_sink_sends_to_a_broadcast_address(tmp_path, require_tool):
    require_tool("oscdump")
    dump = OscdumpReceiver(None, tmp_path / "oscdump.txt")
    sink = VmcSink("vmc", VmcOptions(targets=[f"{BROADCAST}:{dump.port}"]))
    try:
        sink.open()                                # it raised DeviceError 'Permission denied' before
        sent = [0]

        def heard() -> bool:                       # (oscdump needs a moment to bind: send until it hears one)
            sent[0] += 1
            sink.send(frame(sent[0]))
            return any("/VMC/Ext/Blend/Val" in line and "jawOpen" in line for line in dump.lines())

        assert until(heard, 5.0, 0.05), dump.lines()[:10]
        assert any("jawOpen" in line and "0.25" in line for line in dump.lines())
        counters = sink.health()["counters"]
        assert counters.get("dropped", 0) == 0 and counters.get("refused", 0) == 0
    finally:
        sink.close()
        dump.close()
