"""A small Python client for faced: subscribe to frames and status, send control requests.

Example::

    from faced.client import Subscriber, Control

    with Subscriber("tcp://127.0.0.1:5570") as sub:
        frame = sub.next_frame(timeout=1.0)      # dict as in protocol/README.md
        print(frame["seq"], frame["weights"]["jawOpen"])
        frame = sub.latest_frame(timeout=1.0)    # a render loop: the newest, older ones skipped

    with Control("tcp://127.0.0.1:5571") as ctl:
        ctl.request("constant.set", weights={"jawOpen": 0.8})

Subscribers reconnect by themselves (ZeroMQ does), so a daemon restart is survived.

A daemon whose endpoints require CURVE (``curve_secret_key`` / ``curve_clients``) takes
only clients with a listed key: pass ``curve=client_keys("me.key_secret", "daemon.key")``
(both files made by ``faced keys``; the daemon's ``curve_clients`` directory holds
``me.key``).  With a wrong or missing key the daemon sends nothing: a subscriber gets no
frames and a control request times out.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from typing import Any

import zmq

from faced.errors import DeviceError, FacedError, ProtocolError
from faced.runtime.binds import ipv6
from faced.runtime.control import MAX_REQUEST_BYTES
from faced.runtime.curve import ClientKeys, client_keys
from faced.runtime.curve import connect as _curve_connect
from faced.wire import frames

__all__ = ["Subscriber", "Control", "ControlTimeout", "ClientKeys", "client_keys"]


def _connect(sock: zmq.Socket[bytes], endpoint: str) -> None:
    try:
        sock.connect(endpoint)
    except zmq.ZMQError as err:
        sock.close(0)
        raise DeviceError(f"cannot connect to {endpoint!r}: {err}; allowed: tcp://HOST:PORT or ipc://PATH") from err


class ControlTimeout(FacedError):
    """The daemon did not answer a control request in time (is it running?)."""


class Subscriber:
    """SUB socket on the daemon's PUB endpoint; topics 'frame' and/or 'status'."""

    def __init__(self, endpoint: str = "tcp://127.0.0.1:5570", topics: tuple[str, ...] = ("frame", "status"),
                 hwm: int = 1000, curve: ClientKeys | None = None) -> None:
        self.endpoint = endpoint
        self._sock: zmq.Socket[bytes] = zmq.Context.instance().socket(zmq.SUB)
        self._sock.setsockopt(zmq.RCVHWM, hwm)
        self._sock.setsockopt(zmq.LINGER, 0)
        self._sock.setsockopt(zmq.IPV6, ipv6(endpoint))   # tcp://[::1]:PORT only (binds.ipv6)
        _curve_connect(self._sock, curve)
        for t in topics:
            self._sock.setsockopt(zmq.SUBSCRIBE, t.encode())
        _connect(self._sock, endpoint)
        self.errors = 0

    def recv(self, timeout: float | None = None) -> tuple[str, dict[str, Any]] | None:
        """The next (topic, map), or None after ``timeout`` seconds.  Undecodable messages
        are counted in ``errors`` and skipped."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            wait = None if deadline is None else max(0.0, deadline - time.monotonic())
            if not self._sock.poll(None if wait is None else int(wait * 1000)):
                return None
            parts = self._sock.recv_multipart()
            try:
                return frames.decode(parts)
            except ProtocolError:
                self.errors += 1
                if deadline is not None and time.monotonic() >= deadline:
                    return None

    def next(self, topic: str, timeout: float | None = None) -> dict[str, Any] | None:
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            wait = None if deadline is None else max(0.0, deadline - time.monotonic())
            got = self.recv(wait)
            if got is None:
                return None
            if got[0] == topic:
                return got[1]

    def next_frame(self, timeout: float | None = None) -> dict[str, Any] | None:
        return self.next("frame", timeout)

    def next_status(self, timeout: float | None = None) -> dict[str, Any] | None:
        return self.next("status", timeout)

    def wait_for(self, predicate: Callable[[dict[str, Any]], bool], timeout: float = 5.0) -> dict[str, Any] | None:
        """The first frame for which ``predicate(frame)`` is true, or None on timeout."""
        deadline = time.monotonic() + timeout
        while (left := deadline - time.monotonic()) > 0:
            f = self.next_frame(left)
            if f is not None and predicate(f):
                return f
        return None

    def latest(self, topic: str = "frame", timeout: float | None = None) -> dict[str, Any] | None:
        """The newest queued message of ``topic``, older ones skipped (what a render loop
        slower than the daemon wants: ``next`` returns the oldest, which lags further each
        time); when none is queued, the next to arrive within ``timeout`` seconds."""
        newest = None
        while self._sock.poll(0):
            parts = self._sock.recv_multipart()
            try:
                got = frames.decode(parts)
            except ProtocolError:
                self.errors += 1
                continue
            if got[0] == topic:
                newest = got[1]
        return newest if newest is not None else self.next(topic, timeout)

    def latest_frame(self, timeout: float | None = None) -> dict[str, Any] | None:
        return self.latest("frame", timeout)

    def drain(self) -> int:
        """Drop everything queued; returns how many messages."""
        n = 0
        while self._sock.poll(0):
            self._sock.recv_multipart()
            n += 1
        return n

    def close(self) -> None:
        self._sock.close(0)

    def __enter__(self) -> Subscriber:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class Control:
    """REQ client of the control endpoint (JSON requests, one reply each)."""

    def __init__(self, endpoint: str = "tcp://127.0.0.1:5571", timeout: float = 3.0,
                 curve: ClientKeys | None = None) -> None:
        self.endpoint = endpoint
        self.timeout = timeout
        self.curve = curve
        self._sock: zmq.Socket[bytes] | None = None

    def _socket(self) -> zmq.Socket[bytes]:
        if self._sock is None:
            s: zmq.Socket[bytes] = zmq.Context.instance().socket(zmq.REQ)
            s.setsockopt(zmq.LINGER, 0)
            s.setsockopt(zmq.IPV6, ipv6(self.endpoint))
            _curve_connect(s, self.curve)
            _connect(s, self.endpoint)
            self._sock = s
        return self._sock

    def send_raw(self, payload: bytes) -> bytes:
        """The daemon's reply to ``payload``.  One over MAX_REQUEST_BYTES is refused here, in
        the daemon's words: the daemon would refuse it, and one over 4 MiB it would not even
        answer (libzmq drops the connection at the size, and this socket would time out)."""
        if len(payload) > MAX_REQUEST_BYTES:
            raise ProtocolError(f"request of {len(payload)} bytes; allowed: at most {MAX_REQUEST_BYTES} bytes")
        s = self._socket()
        s.send(payload)
        if not s.poll(int(self.timeout * 1000)):
            # a REQ socket that lost its reply is stuck: start over next time
            s.close(0)
            self._sock = None
            raise ControlTimeout(f"no reply from {self.endpoint} within {self.timeout:g} s (is faced running?"
                                 + (" is this client's public key in the daemon's control.curve_clients?)"
                                    if self.curve is not None else
                                    " if it requires CURVE, give --curve-key and --server-key)"))
        return s.recv()

    def request(self, cmd: str, **args: Any) -> dict[str, Any]:
        raw = self.send_raw(json.dumps({"cmd": cmd, **args}).encode())
        reply: dict[str, Any] = json.loads(raw)
        return reply

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close(0)
            self._sock = None

    def __enter__(self) -> Control:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
