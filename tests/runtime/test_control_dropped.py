"""A control request over 4 MiB is dropped by libzmq at its size, unanswered: the daemon
counts the connection that ended so (control.dropped_connections) and says why in its log;
faced.client.Control refuses such a request itself, in the daemon's words, instead of
timing out."""

import json
import socket
import time

import pytest
import zmq

from faced.client import Control
from faced.errors import ProtocolError
from faced.runtime.control import MAX_MESSAGE_BYTES, MAX_REQUEST_BYTES
from faced.testing import DaemonProcess


def _counters(d: DaemonProcess) -> dict:
    return d.ctl("status")["status"]["counters"].get("control", {})


def _wait_count(d: DaemonProcess, key: str, at_least: int, timeout: float = 10.0) -> dict:
    deadline = time.monotonic() + timeout
    while True:
        c = _counters(d)
        if c.get(key, 0) >= at_least or time.monotonic() > deadline:
            return c
        time.sleep(0.1)


def test_a_request_over_the_message_limit_is_counted_and_logged():
    with DaemonProcess() as d:
        for _ in range(5):                  # clients that ask and close are not counted
            assert d.ctl("help")["ok"]
        host, port = d.control_endpoint[len("tcp://"):].rsplit(":", 1)
        socket.create_connection((host, int(port))).close()   # a probe that never speaks ZMTP: neither
        assert d.ctl("help")["ok"]
        assert _counters(d).get("dropped_connections", 0) == 0, _counters(d)
        s = zmq.Context.instance().socket(zmq.REQ)
        s.setsockopt(zmq.LINGER, 0)
        s.connect(d.control_endpoint)
        try:
            s.send(b'{"cmd": "help", "pad": "' + b"x" * MAX_MESSAGE_BYTES + b'"}')
            assert not s.poll(1000)          # no reply can come: libzmq dropped the connection
            c = _wait_count(d, "dropped_connections", 1)
        finally:
            s.close(0)
        assert c.get("dropped_connections", 0) >= 1, c
        assert f"before it sent a whole request (one over {MAX_MESSAGE_BYTES} bytes" in d.log(), d.log()[-2000:]
        assert d.ctl("help")["ok"]


def test_the_client_refuses_an_oversized_request_in_the_daemons_words():
    with DaemonProcess() as d:
        weights = {f"k{i}": 0.5 for i in range(400_000)}   # ~6.5 MB of JSON
        with Control(d.control_endpoint, timeout=2.0) as c:
            with pytest.raises(ProtocolError) as err:
                c.request("constant.set", weights=weights)
            size = len(json.dumps({"cmd": "constant.set", "weights": weights}).encode())
            assert str(err.value) == f"request of {size} bytes; allowed: at most {MAX_REQUEST_BYTES} bytes"
            assert c.request("help")["ok"]    # the same client still works
        assert "dropped_connections" not in _counters(d)
