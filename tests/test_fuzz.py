"""Fuzz a running daemon (``faced run`` on free ports) through both of its inputs with a
seeded RNG: control requests (JSON, msgpack, random bytes, every command with wrong
types, non-finite and huge numbers) and OSC datagrams (every address, wrong type tags,
truncated and nested bundles).  It stays up, answers every request, and a subscriber
sees every frame (no gap in seq).  NaN and infinities are sent one field at a time by
their own test."""

import random
import socket
import time

import zmq

from faced.fuzz import control_requests, osc_datagrams
from faced.testing import DaemonProcess

SEED = 20261217


def _ask(ctx, endpoint, payload, timeout_ms=5000):
    s = ctx.socket(zmq.REQ)
    s.setsockopt(zmq.LINGER, 0)
    s.connect(endpoint)
    try:
        s.send(payload)
        if not s.poll(timeout_ms):
            return None
        return s.recv()
    finally:
        s.close(0)


def _check_alive(d, rec, since):
    assert d.proc.poll() is None, d.log()[-3000:]
    assert rec.wait_frames(30, timeout=10), d.log()[-3000:]
    st = d.ctl("status")
    assert st["ok"], st
    gaps = [g for g in rec.gaps() if g[0] >= since]
    assert gaps == [], f"seq gaps {gaps[:10]}"
    return st["status"]


def _fuzz_control(d, rec, seed, n):
    ctx = zmq.Context.instance()
    rng = random.Random(seed)
    unanswered = []
    for i, payload in enumerate(control_requests(rng, n, finite=True)):
        if _ask(ctx, d.control_endpoint, payload) is None:
            unanswered.append((i, payload[:200]))
            if len(unanswered) > 3:
                break
    return unanswered


def test_control_fuzz_daemon_stays_up_and_answers(seq_recorder):
    with DaemonProcess(rate_hz=60.0) as d:
        rec = seq_recorder(d.zmq_endpoint)
        assert rec.wait_frames(5)
        first = rec.seqs[0]
        unanswered = _fuzz_control(d, rec, SEED, 300)
        assert unanswered == [], (f"no reply (seed {SEED}) to {unanswered}; alive: {d.proc.poll() is None}\n"
                                  f"{d.log()[-4000:]}")
        st = _check_alive(d, rec, first)
        c = st["counters"]["control"]
        assert c["errors"] >= 100 and c.get("undecodable", 0) >= 10, c


def test_osc_fuzz_daemon_stays_up(seq_recorder):
    with DaemonProcess(rate_hz=60.0) as d:
        rec = seq_recorder(d.zmq_endpoint)
        assert rec.wait_frames(5)
        first = rec.seqs[0]
        rng = random.Random(SEED)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            for i, dgram in enumerate(osc_datagrams(rng, 3000, finite=True)):
                s.sendto(dgram, ("127.0.0.1", d.osc_in_port))
                if i % 100 == 0:
                    time.sleep(0.05)   # UDP has no back-pressure: give the receiver a chance
        st = _check_alive(d, rec, first)
        deadline = time.monotonic() + 10
        while (c := st["counters"]["osc_input"])["datagrams"] + c.get("kernel_drops", 0) < 3000 \
                and time.monotonic() < deadline:
            time.sleep(0.2)
            st = d.ctl("status")["status"]
        # every datagram was read or counted as dropped by the kernel (a full socket buffer)
        assert c["datagrams"] + c.get("kernel_drops", 0) == 3000, c
        assert c["datagrams"] >= 1000 and c["malformed"] >= 100 and c["messages"] >= 300, c
        # control still works, and /faced/ control from loopback is still taken
        assert d.ctl("source.disable", name="idle")["ok"]


def _nonfinite_osc():
    from faced.wire import osc

    nan, inf = float("nan"), float("inf")
    for bad in (nan, inf, -inf, 3.4e38):
        yield osc.message("/faced/rig/point", bad, 0.5)
        yield osc.message("/faced/rig/point", 0.5, bad)
        yield osc.message("/VMC/Ext/Blend/Val", "jawOpen", bad)
        yield osc.message("/VMC/Ext/Blend/Apply")
        yield osc.message("/VMC/Ext/Bone/Pos", "Head", 0.0, 0.0, 0.0, bad, 0.0, 0.0, 1.0)
        yield osc.message("/faced/constant/set", "jawOpen", bad)
        yield osc.message("/faced/lipsync/weights", "jawOpen", bad)
        yield osc.message("/faced/lipsync/energies", bad, bad, bad, bad)


def test_non_finite_numbers_in_every_field_are_refused(seq_recorder):
    import json

    from faced.fuzz import non_finite_requests

    with DaemonProcess(rate_hz=60.0) as d:
        rec = seq_recorder(d.zmq_endpoint)
        assert rec.wait_frames(5)
        first = rec.seqs[0]
        ctx = zmq.Context.instance()
        accepted = []
        for req in non_finite_requests():
            raw = _ask(ctx, d.control_endpoint, json.dumps(req).encode())
            assert raw is not None, f"no reply to {req}"
            if json.loads(raw).get("ok"):
                accepted.append(req)
        for dgram in _nonfinite_osc():
            d.send_osc(dgram)
        st = _check_alive(d, rec, first)
        assert accepted == [], f"accepted non-finite values: {accepted[:5]}"
        assert all(s["state"] != "error" for s in st["sources"].values()), st["sources"]
