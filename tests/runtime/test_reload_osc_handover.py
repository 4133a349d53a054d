"""A reload that changes osc_input (here control_from; the address stays) while a sender
streams VMC data and /faced/ requests: every datagram that reached faced's port is read or
counted as dropped by the kernel, and every /faced/ request queued is run or counted as
dropped.  The old input was closed with its socket buffer and its request queue (both
lost, uncounted) and the new one bound after it (datagrams in between met a closed port)."""

from __future__ import annotations

import socket
import threading

from faced.testing import DaemonProcess
from faced.wire import osc
from support.wait import until


def _counters(d: DaemonProcess) -> dict:
    return d.ctl("status")["status"]["counters"].get("osc_input", {})


def test_a_reload_that_changes_the_osc_input_loses_no_datagram_and_no_request():
    vmc = osc.bundle([osc.message("/VMC/Ext/Blend/Val", "jawOpen", 0.5), osc.message("/VMC/Ext/Blend/Apply")])
    control = osc.message("/faced/nosuch/go")   # queued, then run: refused ('unknown source'), counted
    sent = {"datagrams": 0, "control": 0}
    stop = threading.Event()
    with DaemonProcess(disable=("idle",)) as d:
        def blast() -> None:
            with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
                while not stop.is_set():
                    for i in range(10):
                        s.sendto(control if i == 0 else vmc, ("127.0.0.1", d.osc_in_port))
                    sent["datagrams"] += 10
                    sent["control"] += 1

        data = d.config_data()
        data["osc_input"]["control_from"] = ["127.0.0.1", "::1", "127.0.0.2"]
        from tomli_w import dumps
        d.config_path.write_text(dumps(data))
        sender = threading.Thread(target=blast, daemon=True)
        sender.start()
        try:
            assert until(lambda: sent["datagrams"] > 2000, 10.0)
            assert d.ctl("reload")["ok"]
            assert until(lambda: d.log().count("OSC input on 127.0.0.1") == 2, 10.0), d.log()[-3000:]
            n = sent["datagrams"]
            assert until(lambda: sent["datagrams"] > n + 2000, 10.0)
        finally:
            stop.set()
            sender.join(5.0)
        # the reader catches up; one more datagram brings the kernel's last drop count
        seen: list[int] = []
        assert until(lambda: (seen.append(_counters(d).get("datagrams", 0)), len(seen) > 3 and
                              seen[-1] == seen[-4])[1], 20.0, 0.1)
        d.send_osc(osc.message("/VMC/Ext/OK"))
        sent["datagrams"] += 1
        c: dict = {}
        assert until(lambda: (c.update(_counters(d)), c.get("datagrams", 0) + c.get("kernel_drops", 0)
                              == sent["datagrams"])[1], 10.0, 0.1), (sent, c)
        # every /faced/ request that was read was run (refused) or dropped from a full queue, counted
        read_control = sent["control"] - _control_in_kernel_drops(c, sent)
        assert until(lambda: (c.update(_counters(d)), c.get("control_errors", 0) + c.get("control_dropped", 0)
                              >= read_control)[1], 10.0, 0.1), (sent, c)
        assert "Traceback" not in d.log()


def _control_in_kernel_drops(c: dict, sent: dict) -> int:
    """The /faced/ requests the kernel may have dropped (one datagram in ten is one)."""
    return min(sent["control"], c.get("kernel_drops", 0))
