"""Bad input reaches a running daemon: each gets a clear message, is counted in status,
and publishing goes on with no gap in the sequence."""

import json
import socket

import msgpack
import zmq
from pythonosc.osc_bundle_builder import IMMEDIATELY, OscBundleBuilder
from pythonosc.osc_message_builder import OscMessageBuilder

from faced.testing import DaemonProcess, free_port


def osc(address, *args):
    b = OscMessageBuilder(address=address)
    for a in args:
        b.add_arg(a)
    return b.build().dgram


def vmc_bundle(weights):
    bb = OscBundleBuilder(IMMEDIATELY)
    for name, v in weights.items():
        bb.add_content(OscMessageBuilder("/VMC/Ext/Blend/Val").build() if False else _val(name, v))
    bb.add_content(OscMessageBuilder("/VMC/Ext/Blend/Apply").build())
    return bb.build().dgram


def _val(name, v):
    b = OscMessageBuilder("/VMC/Ext/Blend/Val")
    b.add_arg(name)
    b.add_arg(float(v), "f")
    return b.build()


def counters(d):
    r = d.ctl("status")
    assert r["ok"], r
    return r["status"]


def test_vmc_input_drives_external_source_and_bad_packets_are_counted():
    with DaemonProcess(disable=("idle",)) as d, d.subscriber(("frame",)) as sub:
        d.send_osc(vmc_bundle({"jawOpen": 0.8, "eyeBlink_L": 0.4, "notAShape": 1.0}))
        f = sub.wait_for(lambda fr: abs(fr["weights"]["jawOpen"] - 0.8) < 1e-6, timeout=3.0)
        assert f is not None, d.log()
        assert abs(f["weights"]["eyeBlinkLeft"] - 0.4) < 1e-6
        assert f["sources"]["regions"]["jaw"] == "external"

        good = osc("/VMC/Ext/Blend/Val", "jawOpen", 0.5)
        bad = [
            b"\x00\x01garbage",                          # not OSC at all
            good[:len(good) - 3],                         # truncated
            osc("/VMC/Ext/Blend/Val", 3, 0.5),            # wrong argument types (i f)
            osc("/VMC/Ext/Blend/Val", "jawOpen"),         # missing value
            osc("/not/known", 1.0),                       # unknown address
            b"/VMC/Ext/Blend/Val\x00\x00,sf\x00" + b"x" * 3,  # bad string padding
            b"/" + b"a" * 40000,                          # oversized (> 16384)
            osc("/faced/nosuchsource/point", 0.1, 0.2),   # control for an unknown source
        ]
        before = sub.next_frame(timeout=1.0)["seq"]
        for pkt in bad:
            d.send_osc(pkt)
        # publishing goes on: consecutive sequence numbers, no gap
        seqs = []
        for _ in range(30):
            fr = sub.next_frame(timeout=1.0)
            assert fr is not None
            seqs.append(fr["seq"])
        assert seqs == list(range(seqs[0], seqs[0] + 30)) and seqs[0] > before
        st = counters(d)
        c = st["counters"]["osc_input"]
        assert c["malformed"] >= 3, c
        assert c["bad_arguments"] >= 2, c
        assert c["unknown_address"] >= 1, c
        assert c["oversized"] == 1, c
        assert c["control_errors"] == 1, c
        assert c["unknown_names"] >= 1, c
        assert st["sources"]["external"]["unknown_names"] == {"notAShape": 1}
        log = d.log()
        assert "not OSC" in log and "expected arguments (s name, f value)" in log
        assert "larger than osc_input.max_datagram = 16384" in log
        assert "source.command.name: got 'nosuchsource'; allowed: a configured source: " in log


def test_invalid_control_requests_get_one_error_reply_each():
    with DaemonProcess(disable=("idle",)) as d:
        ctx = zmq.Context.instance()
        s = ctx.socket(zmq.REQ)
        s.setsockopt(zmq.LINGER, 0)
        s.connect(d.control_endpoint)
        try:
            cases = [
                (b"not json at all \xff", "neither JSON nor msgpack"),
                (b"{broken json", "neither JSON nor msgpack"),
                (json.dumps([1, 2]).encode(), "a request is a map"),
                (json.dumps({"nocmd": 1}).encode(), "'cmd' must be a command name"),
                (json.dumps({"cmd": "fly"}).encode(), "unknown command 'fly'"),
                (json.dumps({"cmd": "source.enable", "name": "nope"}).encode(),
                 "source.enable.name: got 'nope'; allowed: a configured source: "),
                (json.dumps({"cmd": "source.set", "name": "constant", "priority": "high"}).encode(),
                 "priority: got 'high'; allowed: an integer"),
                (json.dumps({"cmd": "source.set", "name": "constant", "mask": ["elbows"]}).encode(), "'elbows'"),
                (json.dumps({"cmd": "constant.set", "weights": {"jawOpen": 7}}).encode(), "jawOpen: got 7"),
                (json.dumps({"cmd": "constant.set", "weights": {"wings": 0.5}}).encode(), "wings"),
                (msgpack.packb({"cmd": 5}), "'cmd' must be a command name"),
            ]
            for payload, expect in cases:
                s.send(payload)
                assert s.poll(3000), f"no reply to {payload!r}"
                raw = s.recv()
                reply = msgpack.unpackb(raw) if payload[:1] not in b"{[n" else json.loads(raw)
                assert reply["ok"] is False, reply
                assert expect in reply["error"], (expect, reply)
            s.send(json.dumps({"cmd": "status"}).encode())
            assert s.poll(3000)
            st = json.loads(s.recv())["status"]
            assert st["counters"]["control"]["errors"] == len(cases)
        finally:
            s.close(0)


def test_source_control_changes_layers():
    with DaemonProcess(disable=("idle", "rig"),
                       extra="[sources.constant]\nfade_ms = 0\nweights = { jawOpen = 0.5 }\n") as d, \
            d.subscriber(("frame",)) as sub:
        assert sub.wait_for(lambda f: f["weights"]["jawOpen"] == 0.5, 3.0)
        r = d.ctl("source.set", name="constant", weight=0.5)
        assert r["ok"] and r["layer"]["weight"] == 0.5
        assert sub.wait_for(lambda f: abs(f["weights"]["jawOpen"] - 0.25) < 1e-9, 3.0)
        assert d.ctl("source.set", name="constant", mask=["mouth"])["ok"]
        assert sub.wait_for(lambda f: f["weights"]["jawOpen"] == 0.0, 3.0)
        assert d.ctl("source.set", name="constant", mask=["all"], weight=1.0)["ok"]
        assert d.ctl("source.disable", name="constant")["ok"]
        f = sub.wait_for(lambda f: f["weights"]["jawOpen"] == 0.0, 3.0)
        assert f["sources"]["regions"]["jaw"] is None
        srcs = {s["name"]: s for s in d.ctl("sources")["sources"]}
        assert srcs["constant"]["layer"]["enabled"] is False
        assert set(srcs) >= {"idle", "constant", "external"}


def test_port_in_use_is_reported_and_publishing_goes_on():
    busy = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    busy.bind(("127.0.0.1", 0))
    port = busy.getsockname()[1]
    ctl_busy = zmq.Context.instance().socket(zmq.REP)
    ctl_port = free_port()
    try:
        d = DaemonProcess(extra=f"[osc_input]\nport = {port}\n")
        d.config_path.write_text(d.config_text())
        with d, d.subscriber(("frame", "status")) as sub:
            assert sub.next_frame(timeout=2.0) is not None
            st = sub.next_status(timeout=3.0)
            assert st["counters"]["engine"]["osc_bind_errors"] >= 1
            assert f"cannot listen on 127.0.0.1:{port}" in d.log()
            # and the stream goes on
            a = sub.next_frame(timeout=1.0)["seq"]
            b = sub.next_frame(timeout=1.0)["seq"]
            assert b == a + 1
        # a second daemon on the same ZeroMQ port: clear error, the first stays fine
        ctl_busy.bind(f"tcp://127.0.0.1:{ctl_port}")
        d2 = DaemonProcess(extra=f'[control]\nendpoint = "tcp://127.0.0.1:{ctl_port}"\n')
        d2.config_path.write_text(d2.config_text())
        d2.ready_timeout = 5.0
        try:
            d2.start()
        except TimeoutError as err:
            assert "control.endpoint: cannot bind" in str(err)
        else:  # pragma: no cover
            d2.stop()
            raise AssertionError("control endpoint bound twice")
        finally:
            d2._tmp.cleanup()
    finally:
        busy.close()
        ctl_busy.close(0)


def test_a_sender_cannot_write_long_lines_into_the_log():
    """A 15,000-character blendshape name, address or value went whole into one warning
    line each (30 KB lines in the journal on demand); the lines are now cut, the datagrams
    still counted."""
    import socket as _socket

    from faced.wire import osc as wire
    from support.wait import until

    with DaemonProcess(disable=("idle",)) as d:
        with _socket.socket(_socket.AF_INET, _socket.SOCK_DGRAM) as s:
            for data in (wire.message("/VMC/Ext/Blend/Val", "x" * 15000, 0.5),
                         wire.message("/faced/" + "y" * 15000 + "/go"),
                         wire.message("/nosuch" + "z" * 15000),
                         wire.message("/VMC/Ext/Blend/Val", "jawOpen", "q" * 15000)):
                s.sendto(data, ("127.0.0.1", d.osc_in_port))
        c: dict = {}
        assert until(lambda: (c.update(d.ctl("status")["status"]["counters"]["osc_input"]),
                              c.get("datagrams", 0) == 4)[1], 10.0)
        assert c.get("unknown_names") == 1 and c.get("unknown_address") == 1 and c.get("bad_arguments") == 1, c
        assert until(lambda: sum("osc_input: " in ln for ln in d.log().splitlines()) >= 4, 10.0), d.log()[-2000:]
        lines = [ln for ln in d.log().splitlines() if "osc_input: " in ln]
        assert max(map(len, lines)) < 800 and all("characters, cut)" in ln for ln in lines), [ln[:200] for ln in lines]


def test_external_vmc_ops_that_are_no_list_are_named():
    """``external.vmc {ops: "x"}`` was answered 'takes {ops: [...]}, got keys ['ops']'."""
    with DaemonProcess(disable=("idle",)) as d:
        reply = d.ctl("external.vmc", ops="x")
        assert reply == {"ok": False, "error": "external.vmc.ops: got 'x'; allowed: a list of ops ([\"blend\", "
                         "name, value], [\"apply\"], [\"bone\", name, qx, qy, qz, qw])"}, reply
        assert d.ctl("external.vmc")["error"].startswith("external.vmc.ops: got None; allowed: a list of ops")
        assert d.ctl("external.vmc", ops=[], extra=1)["error"] == \
            "external.vmc: takes {ops: [...]}, got keys ['extra', 'ops']"
