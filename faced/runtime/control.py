"""The control endpoint: ZeroMQ REP, one reply per request.

Consumes requests as JSON text (a map with ``cmd``) or msgpack maps; emits the engine's
reply in the same encoding.  A request that is not valid JSON/msgpack gets an error reply
(never silence: a REQ client would hang).  Runs on its own thread.
"""

from __future__ import annotations

import json
import logging
import threading
from collections.abc import Callable
from typing import Any

import msgpack
import zmq

from faced.errors import DeviceError
from faced.runtime.stats import Counters

log = logging.getLogger("faced.control")


def decode_request(raw: bytes) -> tuple[object, str]:
    """(request, encoding) where encoding is 'json' or 'msgpack'; raises ValueError."""
    stripped = raw.lstrip()
    if stripped[:1] in (b"{", b"["):
        return json.loads(raw.decode("utf-8")), "json"
    return msgpack.unpackb(raw, raw=False), "msgpack"


def encode_reply(reply: dict, encoding: str) -> bytes:
    if encoding == "json":
        return json.dumps(reply, default=_jsonable).encode("utf-8")
    return msgpack.packb(reply, use_bin_type=True, default=_jsonable)


def _jsonable(obj):
    if hasattr(obj, "tolist"):
        return obj.tolist()
    if isinstance(obj, (set, frozenset, tuple)):
        return list(obj)
    return str(obj)


class ControlServer:
    def __init__(self, handle: Callable[[Any], dict], counters: Counters, endpoint: str) -> None:
        self.handle = handle
        self.counters = counters
        self.endpoint = endpoint
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.bound: str | None = None

    def start(self) -> None:
        ctx = zmq.Context.instance()
        self._sock = ctx.socket(zmq.REP)
        self._sock.setsockopt(zmq.LINGER, 0)
        try:
            self._sock.bind(self.endpoint)
        except zmq.ZMQError as err:
            self._sock.close(0)
            raise DeviceError(f"control.endpoint: cannot bind {self.endpoint!r}: {err}"
                              + (" (is another faced running?)" if err.errno == zmq.EADDRINUSE else "")) from err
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
        try:
            while not self._stop.is_set():
                if not poller.poll(100):
                    continue
                raw = self._sock.recv()
                try:
                    req, enc = decode_request(raw)
                except (ValueError, UnicodeDecodeError, msgpack.exceptions.ExtraData,
                        msgpack.exceptions.UnpackException) as err:
                    self.counters.count("control", "errors")
                    self.counters.count("control", "undecodable")
                    reply = {"ok": False, "error": f"request is neither JSON nor msgpack ({len(raw)} bytes): {err}"}
                    self._sock.send(encode_reply(reply, "json"))
                    continue
                reply = self.handle(req)
                try:
                    self._sock.send(encode_reply(reply, enc))
                except (TypeError, ValueError) as err:
                    self._sock.send(encode_reply({"ok": False, "error": f"reply not encodable: {err}"}, enc))
        finally:
            self._sock.close(0)
