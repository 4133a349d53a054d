"""A control request of megabytes is refused unread with its size and the limit, counted,
and the daemon keeps answering and publishing."""

import json

import zmq

from faced.runtime.control import MAX_REQUEST_BYTES
from faced.testing import DaemonProcess


def _raw_request(endpoint: str, payload: bytes, timeout_ms: int) -> bytes | None:
    """``payload`` on a fresh REQ socket: the reply, or None when none came within ``timeout_ms``."""
    s = zmq.Context.instance().socket(zmq.REQ)
    s.setsockopt(zmq.LINGER, 0)
    s.connect(endpoint)
    try:
        s.send(payload)
        return s.recv() if s.poll(timeout_ms) else None
    finally:
        s.close(0)


def test_an_oversized_request_is_refused_unread(seq_recorder):
    with DaemonProcess() as d:
        rec = seq_recorder(d.zmq_endpoint)
        assert rec.wait_frames(5)
        first = rec.seqs[0]
        weights = {f"k{i}": 0.5 for i in range(120_000)}   # ~2 MB of JSON
        payload = json.dumps({"cmd": "constant.set", "weights": weights}).encode()
        assert len(payload) > MAX_REQUEST_BYTES
        raw = _raw_request(d.control_endpoint, payload, 10_000)
        assert raw is not None, d.log()[-3000:]
        reply = json.loads(raw)
        assert reply == {"ok": False, "error": f"request of {len(payload)} bytes; allowed: at most "
                                               f"{MAX_REQUEST_BYTES} bytes"}, reply
        st = d.ctl("status")["status"]
        assert st["counters"]["control"]["oversized"] == 1, st["counters"]["control"]
        # a request just under the limit is still read and answered on its own merits
        near = json.dumps({"cmd": "help", "pad": "x" * (MAX_REQUEST_BYTES - 100)}).encode()
        assert len(near) <= MAX_REQUEST_BYTES
        with d.control() as c:
            assert json.loads(c.send_raw(near))["error"] == "help: takes no fields; got 'pad'"
        assert rec.wait_frames(30, timeout=10)
        assert [g for g in rec.gaps() if g[0] >= first] == []


def test_an_oversized_msgpack_request_gets_a_msgpack_reply():
    """A msgpack client decodes every reply as msgpack: the refusal comes in its encoding."""
    import msgpack

    with DaemonProcess() as d:
        payload = msgpack.packb({"cmd": "constant.set", "weights": {f"k{i}": 0.5 for i in range(120_000)}})
        assert len(payload) > MAX_REQUEST_BYTES
        raw = _raw_request(d.control_endpoint, payload, 10_000)
        assert raw is not None, d.log()[-3000:]
        reply = msgpack.unpackb(raw, raw=False)
        assert reply == {"ok": False, "error": f"request of {len(payload)} bytes; allowed: at most "
                                               f"{MAX_REQUEST_BYTES} bytes"}, reply


def _peak_rss_kib(pid: int) -> int:
    with open(f"/proc/{pid}/status") as f:
        return next(int(ln.split()[1]) for ln in f if ln.startswith("VmHWM:"))


def test_a_huge_request_is_not_received_into_memory(seq_recorder):
    """A 192 MiB request was received whole (the daemon's peak memory grew by it, twice over)
    before being refused; now libzmq drops the connection at the size, the daemon's memory
    stays where it was, and it keeps answering and publishing."""
    from faced.runtime.control import MAX_MESSAGE_BYTES

    with DaemonProcess() as d:
        rec = seq_recorder(d.zmq_endpoint)
        assert rec.wait_frames(5)
        first = rec.seqs[0]
        assert d.ctl("help")["ok"]
        before = _peak_rss_kib(d.proc.pid)
        payload = b'{"cmd": "help", "pad": "' + b"x" * (192 << 20) + b'"}'
        assert len(payload) > MAX_MESSAGE_BYTES
        replied = _raw_request(d.control_endpoint, payload, 2_000) is not None
        del payload
        assert d.ctl("help")["ok"], d.log()[-3000:]
        grew_mib = (_peak_rss_kib(d.proc.pid) - before) / 1024
        assert grew_mib < 32, f"peak memory grew by {grew_mib:.0f} MiB"
        assert not replied   # the connection was dropped: no reply (the client's timeout)
        # one between the limits is still read and refused with its size (the test above: 2 MB)
        assert rec.wait_frames(30, timeout=10)
        assert [g for g in rec.gaps() if g[0] >= first] == []
