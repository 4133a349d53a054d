"""The control endpoint: ZeroMQ REP, one reply per request.

Consumes requests as JSON text (a map with ``cmd``) or msgpack maps; emits the engine's
reply in the same encoding.  A request that is not valid JSON/msgpack gets an error reply
(never silence: a REQ client would hang); so does one larger than MAX_REQUEST_BYTES
(1 MiB), undecoded.  One larger than MAX_MESSAGE_BYTES (4 MiB) is not received at all: libzmq
closes that client's connection as the message's size arrives (the client gets no reply and
times out), so no request can fill the daemon's memory; a socket monitor sees the connection
end with no request read from it and counts it (``control.dropped_connections``, with a
warning naming the limit).  faced.client.Control refuses such a request itself, with the
daemon's wording.  Runs on its own thread.

With ``control.curve_secret_key`` and ``control.curve_clients`` the endpoint is a CURVE
server (faced.runtime.curve): only clients whose public key is in that directory get a
handshake, so others get no reply at all.  A bind to a non-loopback address needs this
(check-config refuses it otherwise).
"""

from __future__ import annotations

import json
import logging
import threading
import time
from collections.abc import Callable
from typing import Any

import msgpack
import zmq

from faced.errors import DeviceError
from faced.runtime import curve
from faced.runtime.binds import ipv6, permission_hint
from faced.runtime.stats import Counters, RateLimitedLog

__all__ = ["ConnectionWatch", "ControlServer", "MAX_MESSAGE_BYTES", "MAX_REQUEST_BYTES", "decode_request",
           "encode_reply"]

log = logging.getLogger("faced.control")

#: Larger requests are refused unread (the largest real one, a VMC datagram's ops, is < 64 KiB).
MAX_REQUEST_BYTES = 1 << 20
#: Larger messages are not even received: libzmq drops the connection on reading the size in
#: the frame header (ZMQ_MAXMSGSIZE), so no client makes the daemon hold a message it sends
#: (one of 1 GB was received whole, into memory, before its refusal); no reply can go back.
MAX_MESSAGE_BYTES = 4 * MAX_REQUEST_BYTES
_WATCHED = zmq.EVENT_ACCEPTED | zmq.EVENT_DISCONNECTED | zmq.EVENT_HANDSHAKE_FAILED_NO_DETAIL \
    | zmq.EVENT_HANDSHAKE_FAILED_PROTOCOL | zmq.EVENT_HANDSHAKE_FAILED_AUTH
_FAILED = _WATCHED & ~(zmq.EVENT_ACCEPTED | zmq.EVENT_DISCONNECTED)
#: Requests a client may have waiting (a REQ client has one; more come from DEALER sockets).
_RCVHWM = 16


def decode_request(raw: bytes) -> tuple[object, str]:
    """(request, encoding) where encoding is 'json' or 'msgpack'; raises ValueError."""
    stripped = raw.lstrip()
    if stripped[:1] in (b"{", b"["):
        return json.loads(raw.decode("utf-8")), "json"
    return msgpack.unpackb(raw, raw=False), "msgpack"


def encode_reply(reply: dict[str, Any], encoding: str) -> bytes:
    if encoding == "json":
        return json.dumps(reply, default=_jsonable).encode("utf-8")
    out: bytes = msgpack.packb(reply, use_bin_type=True, default=_jsonable)
    return out


def _jsonable(obj: Any) -> Any:
    if hasattr(obj, "tolist"):
        return obj.tolist()
    if isinstance(obj, (set, frozenset, tuple)):
        return list(obj)
    return str(obj)


class ConnectionWatch:
    """Which accepted connections ended with no request read from them (the daemon's
    socket monitor events and each request's source fd).  libzmq ends a connection whose
    message is over MAX_MESSAGE_BYTES at its size, with no event of its own: such a
    connection ends having sent nothing we read.  A client that connects and closes without
    asking counts too (a REQ client's automatic reconnect after the drop, never used, is
    one); connections whose handshake failed (a port probe, a CURVE key refused) do not:
    libzmq reports that failure just before their disconnect."""

    def __init__(self) -> None:
        self.requests: dict[int, int] = {}
        self._failed = False

    def event(self, event: int, fd: int) -> bool:
        """Feed one monitor event; true when it ends a connection that sent no request."""
        if event & _FAILED:
            self._failed = True
        elif event == zmq.EVENT_ACCEPTED:
            self.requests[fd] = 0
        elif event == zmq.EVENT_DISCONNECTED:
            failed, self._failed = self._failed, False
            return self.requests.pop(fd, 1) == 0 and not failed
        return False

    def request(self, fd: int) -> None:
        if fd in self.requests:
            self.requests[fd] += 1


class ControlServer:
    def __init__(self, handle: Callable[[Any], dict], counters: Counters, endpoint: str,
                 curve_secret_key: str = "", curve_clients: str = "") -> None:
        self.handle = handle
        self.counters = counters
        self.endpoint = endpoint
        self.curve_secret_key = curve_secret_key
        self.curve_clients = curve_clients
        self._domain = f"faced-control-{id(self)}"
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.bound: str | None = None
        self._rlog = RateLimitedLog(log)

    def start(self, rebind_s: float = 0.0) -> None:
        """Bind and serve.  ``rebind_s``: how long to retry a bind refused with 'address in
        use' (a restart at the same address: the old listener closes in libzmq's I/O thread,
        after its socket is closed)."""
        ctx: zmq.Context[zmq.Socket[bytes]] = zmq.Context.instance()
        self._sock: zmq.Socket[bytes] = ctx.socket(zmq.REP)
        self._sock.setsockopt(zmq.LINGER, 0)
        self._sock.setsockopt(zmq.IPV6, ipv6(self.endpoint))  # tcp://[::1]:PORT only (binds.ipv6)
        self._sock.setsockopt(zmq.MAXMSGSIZE, MAX_MESSAGE_BYTES)
        self._sock.setsockopt(zmq.RCVHWM, _RCVHWM)
        try:
            if self.curve_secret_key or self.curve_clients:
                curve.serve(self._sock, self.curve_secret_key, self.curve_clients, self._domain, "control")
            elif not curve.is_local_endpoint(self.endpoint):
                raise DeviceError(f"control.endpoint: {self.endpoint!r} is reachable from other machines; "
                                  "set control.curve_secret_key and control.curve_clients (faced keys)")
        except DeviceError:
            self._sock.close(0)
            curve.release(self._domain)
            raise
        deadline = time.monotonic() + rebind_s
        try:
            while True:
                try:
                    self._sock.bind(self.endpoint)
                    break
                except zmq.ZMQError as err:
                    if err.errno != zmq.EADDRINUSE or time.monotonic() >= deadline:
                        raise
                    time.sleep(0.02)
        except zmq.ZMQError as err:
            self._sock.close(0)
            curve.release(self._domain)
            hint = "is another faced running?" if err.errno == zmq.EADDRINUSE else \
                permission_hint(err.errno, self.endpoint.rsplit(":", 1)[-1], "control.endpoint")
            raise DeviceError(f"control.endpoint: cannot bind {self.endpoint!r}: {err}"
                              + (f" ({hint})" if hint else "")) from err
        self.bound = self._sock.getsockopt_string(zmq.LAST_ENDPOINT)
        self._thread = threading.Thread(target=self._run, name="faced-control", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(2.0)

    def _run(self) -> None:
        poller = zmq.Poller()
        poller.register(self._sock, zmq.POLLIN)
        monitor = self._sock.get_monitor_socket(_WATCHED)
        poller.register(monitor, zmq.POLLIN)
        watch = ConnectionWatch()
        next_refresh = time.monotonic() + 2.0
        try:
            while not self._stop.is_set():
                if time.monotonic() >= next_refresh:
                    next_refresh = time.monotonic() + 2.0
                    curve.refresh()
                if not poller.poll(100):
                    continue
                while True:   # the events before each request: they name its connection (fds are reused)
                    while monitor.poll(0):
                        self._monitor_event(monitor, watch)
                    if self._stop.is_set() or not self._sock.poll(0):
                        break
                    self._serve_one(watch)
        finally:
            self._sock.disable_monitor()
            monitor.close(0)
            self._sock.close(linger=200)   # the reply to the request that stopped us (a reload) still goes out
            curve.release(self._domain)

    def _monitor_event(self, monitor: zmq.Socket[bytes], watch: ConnectionWatch) -> None:
        parts = monitor.recv_multipart()
        if len(parts) < 1 or len(parts[0]) < 6:
            return
        event, value = int.from_bytes(parts[0][:2], "little"), int.from_bytes(parts[0][2:6], "little")
        if watch.event(event, value):
            self.counters.count("control", "dropped_connections")
            self._rlog.warn("dropped", "control: a client's connection ended before it sent a whole request "
                            f"(one over {MAX_MESSAGE_BYTES} bytes is dropped at its size, unanswered: the "
                            "client times out)", time.monotonic())

    def _serve_one(self, watch: ConnectionWatch) -> None:
        try:
            frames_in = self._sock.recv_multipart(copy=False)
            watch.request(frames_in[0].get(zmq.SRCFD))
            parts = [f.bytes for f in frames_in]
            try:
                out = self.answer(parts)
            except Exception as err:  # one reply per request, always
                log.exception("control: answering a request failed")
                self.counters.count("control", "internal_errors")
                out = encode_reply({"ok": False, "error": f"internal error: {type(err).__name__}"}, "json")
            self._sock.send(out)
        except zmq.ZMQError as err:  # a peer that went away mid-request
            self.counters.count("control", "socket_errors")
            self._rlog.warn("socket", f"control: socket error: {err}", time.monotonic())

    def _bad(self, kind: str, msg: str) -> None:
        self.counters.count("control", "errors")
        self.counters.count("control", kind)
        self._rlog.warn(kind, f"control: {msg}", time.monotonic())

    def answer(self, parts: list[bytes]) -> bytes:
        """The encoded reply to one request (always exactly one, whatever came in)."""
        if len(parts) != 1:
            self._bad("undecodable", f"a request is one message part, got {len(parts)}")
            return encode_reply({"ok": False, "error": f"a request is one message part, got {len(parts)}"}, "json")
        raw = parts[0]
        if len(raw) > MAX_REQUEST_BYTES:   # decoding megabytes holds the GIL: the tick would stall
            self._bad("oversized", f"request of {len(raw)} bytes refused (at most {MAX_REQUEST_BYTES})")
            enc = "json" if raw[:64].lstrip()[:1] in (b"{", b"[") else "msgpack"   # as decode_request tells them
            return encode_reply({"ok": False, "error": f"request of {len(raw)} bytes; allowed: at most "
                                 f"{MAX_REQUEST_BYTES} bytes"}, enc)
        try:
            req, enc = decode_request(raw)
        except (ValueError, UnicodeDecodeError, RecursionError, msgpack.exceptions.ExtraData,
                msgpack.exceptions.UnpackException) as err:
            self._bad("undecodable", f"request is neither JSON nor msgpack ({len(raw)} bytes): {err}")
            return encode_reply({"ok": False, "error": f"request is neither JSON nor msgpack "
                                 f"({len(raw)} bytes): {err}"}, "json")
        try:
            reply = self.handle(req)
        except Exception as err:  # the endpoint keeps answering
            log.exception("control request failed")
            reply = {"ok": False, "error": f"internal error: {type(err).__name__}: {err}"}
        if not reply.get("ok"):
            cmd = req.get("cmd") if isinstance(req, dict) else None
            self._rlog.warn("rejected", f"control: request {str(cmd)[:40]!r} rejected: "
                            f"{str(reply.get('error'))[:300]}", time.monotonic())
        try:
            return encode_reply(reply, enc)
        except (TypeError, ValueError, OverflowError) as err:
            self.counters.count("control", "unencodable_replies")
            return encode_reply({"ok": False, "error": f"reply not encodable: {err}"}, enc)
