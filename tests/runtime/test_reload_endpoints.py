"""A reload that moves the control endpoint or the OSC input, asked for over that very
endpoint (``faced ctl reload FILE``, ``/faced/reload`` over OSC): the reply comes back,
the endpoint then answers at its new address, the other endpoint keeps answering and
frames keep coming with no gap in seq."""

from __future__ import annotations

import socket

from faced.testing import DaemonProcess, free_port, free_udp_port
from faced.wire import osc
from support.wait import until


def _osc_datagrams(d: DaemonProcess) -> int:
    return d.ctl("status")["status"]["counters"].get("osc_input", {}).get("datagrams", 0)


def _send(port: int, data: bytes) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.sendto(data, ("127.0.0.1", port))


def test_ctl_reload_that_moves_the_control_endpoint(seq_recorder):
    with DaemonProcess() as d:
        rec = seq_recorder(d.zmq_endpoint)
        assert rec.wait_frames(5)
        first = rec.seqs[0]
        old_ctl, old_osc = d.control_endpoint, d.osc_in_port
        new_ctl, new_osc = f"tcp://127.0.0.1:{free_port()}", free_udp_port()
        d.control_endpoint, d.osc_in_port = new_ctl, new_osc
        moved = d.dir / "moved.toml"
        moved.write_text(d.config_text())
        d.control_endpoint, d.osc_in_port = old_ctl, old_osc
        reply = d.ctl("reload", path=str(moved))
        assert reply["ok"], reply
        # the control endpoint answers at its new address, the OSC input listens at its new port
        d.control_endpoint, d.osc_in_port = new_ctl, new_osc
        assert until(lambda: _answers(d), 10.0), d.log()[-3000:]
        before = _osc_datagrams(d)
        assert until(lambda: (_send(d.osc_in_port, osc.message("/faced/ping")), _osc_datagrams(d) > before)[1],
                     10.0, 0.2), d.log()[-3000:]
        assert rec.wait_frames(30, timeout=10)
        assert [g for g in rec.gaps() if g[0] >= first] == []
        assert "cannot join current thread" not in d.log()


def test_osc_reload_that_moves_the_osc_input(seq_recorder):
    with DaemonProcess() as d:
        rec = seq_recorder(d.zmq_endpoint)
        assert rec.wait_frames(5)
        first = rec.seqs[0]
        old_osc = d.osc_in_port
        d.osc_in_port = free_udp_port()
        d.config_path.write_text(d.config_text())
        new_osc, d.osc_in_port = d.osc_in_port, old_osc
        d.send_osc(osc.message("/faced/reload"))
        assert until(lambda: d.ctl("status")["status"]["counters"]["engine"].get("reloads", 0) == 1, 10.0), \
            d.log()[-3000:]
        before = _osc_datagrams(d)
        assert until(lambda: (_send(new_osc, osc.message("/faced/ping")), _osc_datagrams(d) > before)[1],
                     10.0, 0.2), d.log()[-3000:]
        # /faced/ control still works at the new port
        _send(new_osc, osc.message("/faced/source/disable", "idle"))
        assert until(lambda: not d.ctl("status")["status"]["sources"]["idle"]["enabled"], 10.0), d.log()[-3000:]
        assert rec.wait_frames(30, timeout=10)
        assert [g for g in rec.gaps() if g[0] >= first] == []
        assert "cannot join current thread" not in d.log()


def _answers(d: DaemonProcess) -> bool:
    try:
        with d.control() as c:
            return bool(c.request("help").get("ok"))
    except Exception:  # noqa: BLE001 - not bound yet
        return False


def test_a_move_to_an_address_in_use_keeps_the_old_endpoints_serving(seq_recorder):
    """The new address is taken by another program: the old control endpoint and OSC input
    keep serving (the daemon stays reachable to fix it) until the new ones can bind."""
    import zmq

    ctx = zmq.Context.instance()
    with DaemonProcess() as d, ctx.socket(zmq.REP) as taken_ctl, \
            socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as taken_osc:
        taken_ctl.setsockopt(zmq.LINGER, 0)
        new_ctl = f"tcp://127.0.0.1:{free_port()}"
        taken_ctl.bind(new_ctl)
        taken_osc.bind(("127.0.0.1", 0))
        new_osc = taken_osc.getsockname()[1]
        old_ctl, old_osc = d.control_endpoint, d.osc_in_port
        d.control_endpoint, d.osc_in_port = new_ctl, new_osc
        moved = d.dir / "moved.toml"
        moved.write_text(d.config_text())
        d.control_endpoint, d.osc_in_port = old_ctl, old_osc
        assert d.ctl("reload", path=str(moved))["ok"]
        assert until(lambda: d.ctl("status")["status"]["counters"]["engine"].get("osc_bind_errors", 0) >= 1
                     and d.ctl("status")["status"]["counters"]["engine"].get("control_bind_errors", 0) >= 1,
                     10.0), d.log()[-3000:]
        # the old ones still answer
        assert _answers(d), d.log()[-3000:]
        before = _osc_datagrams(d)
        assert until(lambda: (_send(old_osc, osc.message("/faced/ping")), _osc_datagrams(d) > before)[1],
                     10.0, 0.2), d.log()[-3000:]
        # the addresses come free: the endpoints move there, the old ones stop
        taken_ctl.close(0)
        taken_osc.close()
        d.control_endpoint = new_ctl
        assert until(lambda: _answers(d), 15.0), d.log()[-3000:]
        before = _osc_datagrams(d)
        assert until(lambda: (_send(new_osc, osc.message("/faced/ping")), _osc_datagrams(d) > before)[1],
                     15.0, 0.2), d.log()[-3000:]
        d.control_endpoint = old_ctl
        assert not _answers(d)
