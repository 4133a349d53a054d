"""The ``zmq`` sink: ZeroMQ PUB of ``[b"frame", msgpack map]`` and ``[b"status", map]``.

Consumes fused frames and status maps; emits multipart messages on every bound endpoint.
A send high-water mark makes a slow subscriber lose frames instead of blocking the
publisher (PUB drops by design); sends are non-blocking and a full queue is counted.

With ``curve_secret_key`` and ``curve_clients`` the publisher is a CURVE server
(faced.runtime.curve): only subscribers whose public key is in that directory get frames.
Binding to a non-loopback address needs this (check-config refuses it otherwise).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from faced.core.frame import FusedFrame
from faced.errors import DeviceError
from faced.runtime import curve
from faced.runtime.binds import ipv6, permission_hint
from faced.schema import opt
from faced.sinks.base import Sink
from faced.wire import frames

if TYPE_CHECKING:
    import zmq


@dataclass(frozen=True)
class ZmqOptions:
    endpoints: list[str] = opt(["tcp://127.0.0.1:5570"], "ZeroMQ endpoints to bind (tcp://host:port, ipc://path)")
    hwm: int = opt(100, "send high-water mark per subscriber, in messages", min=1, max=1_000_000)
    include_extra: bool = opt(True, "publish per-source details (rig point, lip-sync energies) in 'extra'")
    curve_secret_key: str = opt("", "the daemon's secret key file (faced keys); with curve_clients, "
                                "subscribers must authenticate with CURVE (needed for a non-loopback bind)")
    curve_clients: str = opt("", "directory of the public key files (NAME.key) of the subscribers allowed in")


class ZmqSink(Sink):
    kind = "zmq"
    Options = ZmqOptions

    def _open(self) -> None:
        import zmq  # here, so that validating a config does not load ZeroMQ

        self._zmq = zmq
        # send flags as plain ints: or-ing pyzmq's flag enums per frame runs enum code
        self._flags_more, self._flags_last = int(zmq.NOBLOCK | zmq.SNDMORE), int(zmq.NOBLOCK)
        ctx: zmq.Context[zmq.Socket[bytes]] = zmq.Context.instance()
        self._sock: zmq.Socket[bytes] = ctx.socket(zmq.PUB)
        self._sock.setsockopt(zmq.SNDHWM, self.options.hwm)
        self._sock.setsockopt(zmq.LINGER, 0)
        self._raw_send = super(type(self._sock), self._sock).send
        self._domain = f"faced-sink-{self.name}-{id(self)}"
        o = self.options
        setting = f"sinks.{self.name}"
        try:
            if o.curve_secret_key or o.curve_clients:
                curve.serve(self._sock, o.curve_secret_key, o.curve_clients, self._domain, setting)
            else:
                remote = [ep for ep in o.endpoints if not curve.is_local_endpoint(ep)]
                if remote:
                    raise DeviceError(f"{setting}.endpoints: {remote[0]!r} is reachable from other machines; "
                                      f"set {setting}.curve_secret_key and {setting}.curve_clients (faced keys)")
        except DeviceError:
            self._sock.close(0)
            curve.release(self._domain)
            raise
        for ep in o.endpoints:
            try:
                self._sock.setsockopt(zmq.IPV6, ipv6(ep))   # tcp://[::1]:PORT only (binds.ipv6)
                self._sock.bind(ep)
            except zmq.ZMQError as err:
                self._sock.close(0)
                curve.release(self._domain)
                why = f"is another faced running? change sinks.{self.name}.endpoints" \
                    if err.errno == zmq.EADDRINUSE else \
                    permission_hint(err.errno, ep.rsplit(":", 1)[-1], f"sinks.{self.name}.endpoints")
                hint = f" ({why})" if why else ""
                raise DeviceError(f"sinks.{self.name}.endpoints: cannot bind {ep!r}: {err}{hint}") from err

    def _close(self) -> None:
        self._sock.close(0)
        curve.release(self._domain)

    def _send(self, frame: FusedFrame) -> bool:
        return self._send_parts(frames.encode_frame(frame, self.options.include_extra))

    def _send_parts(self, parts: list[bytes]) -> bool:
        # two plain sends (pyzmq's send_multipart adds checks per part) through the
        # compiled socket's own send (pyzmq's Python-level send only adds the DRAFT
        # routing_id/group arguments); a PUB socket drops a whole message at the
        # high-water mark, so the second part never blocks
        send = self._raw_send
        try:
            send(parts[0], self._flags_more)
        except self._zmq.Again:
            return False
        send(parts[1], self._flags_last)
        return True

    def _prepare_status(self, status: dict[str, Any]) -> Any:
        return frames.encode_status(status)

    def _send_status(self, status: dict[str, Any], prepared: Any = None) -> None:
        if not self._send_parts(prepared if prepared is not None else frames.encode_status(status)):
            self.count("dropped")


SINK = ZmqSink

__all__ = ["ZmqSink", "ZmqOptions", "SINK"]
