"""The OSC input: VMC from other tools and faced's own ``/faced/...`` control addresses.

Consumes UDP datagrams (OSC messages or bundles) on ``osc_input.host:port`` (39540 by
default, the VMC Assistant port); emits requests through one ``handle(request)`` callable (the engine's), nothing else:

* ``/VMC/Ext/Blend/Val (s, f)``, ``/VMC/Ext/Blend/Apply`` and ``/VMC/Ext/Bone/Pos (s, 7 f)``
  for ``Head``: the VMC data of one datagram, in order, as one ``<external>.vmc`` request
  to the external source (surplus arguments are ignored, as the VMC spec asks; wrong
  types are refused);
* ``/VMC/Ext/OK``, ``/VMC/Ext/T``, ``/VMC/Ext/Root/Pos``, other ``/VMC/...`` -> accepted, ignored;
* ``/faced/source/enable s``, ``/faced/source/disable s``, ``/faced/calibrate``,
  ``/faced/reload`` -> the same control commands as the control endpoint;
* ``/faced/<source>/<command> args...`` -> that source's command with ``{"args": [...]}``
  (e.g. ``/faced/rig/point f f``, ``/faced/constant/set s f``).

Malformed or truncated packets, wrong argument types, unknown addresses and oversized
datagrams are counted (``status.counters.osc_input``) and logged at a limited rate with
what was wrong; nothing here can stop the tick loop.  Runs on its own thread.
"""

from __future__ import annotations

import logging
import socket
import threading
import time
from collections.abc import Callable
from typing import Any

from faced.errors import DeviceError, ProtocolError
from faced.runtime.stats import Counters, RateLimitedLog
from faced.wire import osc

log = logging.getLogger("faced.osc_input")

_IGNORED_VMC = ("/VMC/Ext/OK", "/VMC/Ext/T", "/VMC/Ext/Root/Pos")


class OscInput:
    def __init__(self, handle: Callable[[Any], dict], counters: Counters, host: str, port: int,
                 max_datagram: int, external_source: str) -> None:
        self.handle = handle
        self.counters = counters
        self.host, self.port = host, port
        self.max_datagram = max_datagram
        self.external_name = external_source
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._rlog = RateLimitedLog(log)
        self.bound_port: int | None = None

    def start(self) -> None:
        fam = socket.AF_INET6 if ":" in self.host else socket.AF_INET
        self._sock = socket.socket(fam, socket.SOCK_DGRAM)
        try:
            self._sock.bind((self.host, self.port))
        except OSError as err:
            self._sock.close()
            raise DeviceError(f"osc_input: cannot listen on {self.host}:{self.port}: {err.strerror}"
                              " (another VMC tool or faced running? change osc_input.port)") from err
        self._sock.settimeout(0.1)
        self.bound_port = self._sock.getsockname()[1]
        self._thread = threading.Thread(target=self._run, name="faced-osc-in", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(2.0)
        self._sock.close()

    def _bad(self, kind: str, msg: str) -> None:
        self.counters.count("osc_input", kind)
        self.counters.count("osc_input", "errors")
        self._rlog.warn(kind, f"osc_input: {msg}", time.monotonic())

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                data, addr = self._sock.recvfrom(self.max_datagram + 1)
            except TimeoutError:
                continue
            except OSError as err:
                if self._stop.is_set():
                    return
                self._bad("socket_errors", f"receive failed: {err}")
                continue
            self.counters.count("osc_input", "datagrams")
            if len(data) > self.max_datagram:
                self._bad("oversized", f"datagram from {addr[0]}:{addr[1]} is larger than "
                          f"osc_input.max_datagram = {self.max_datagram} bytes; dropped")
                continue
            self.handle_datagram(data, addr)

    def handle_datagram(self, data: bytes, addr: tuple = ("?", 0)) -> None:
        try:
            messages = osc.decode(data)
        except ProtocolError as err:
            self._bad("malformed", f"from {addr[0]}:{addr[1]}: {err}")
            return
        ops: list[list] = []
        for m in messages:
            self.counters.count("osc_input", "messages")
            try:
                self._route(m, ops)
            except ProtocolError as err:
                self._bad("bad_arguments", str(err))
        if ops:
            self._send_vmc(ops)

    def _send_vmc(self, ops: list[list]) -> None:
        """One request per datagram for the VMC data it held, in order (the VMC rule:
        Blend/Val values take effect on Apply)."""
        reply = self.handle({"cmd": f"{self.external_name}.vmc", "ops": ops})
        if not reply.get("ok"):
            self._bad("bad_arguments", f"VMC data refused: {reply.get('error')}")
            return
        unknown = (reply.get("result") or {}).get("unknown") or []
        if unknown:
            self.counters.count("osc_input", "unknown_names", len(unknown))
            self._rlog.warn("unknown_name", f"osc_input: /VMC/Ext/Blend/Val: unknown blendshape names "
                            f"{sorted(set(unknown))!r} (allowed: ARKit names, _L/_R spellings)", time.monotonic())

    def _route(self, m: osc.OscMessage, ops: list[list]) -> None:
        a = m.address
        if a == "/VMC/Ext/Blend/Val":
            # the VMC spec: receivers ignore arguments beyond those they know
            if len(m.args) < 2 or not isinstance(m.args[0], str) or m.typetags[1:2] not in ("f", "d", "i"):
                raise ProtocolError(f"{a}: expected arguments (s name, f value), got type tags "
                                    f"',{m.typetags}' {list(m.args)!r}")
            ops.append(["blend", m.args[0], float(m.args[1])])
        elif a == "/VMC/Ext/Blend/Apply":
            ops.append(["apply"])
        elif a == "/VMC/Ext/Bone/Pos":
            if len(m.typetags) < 8 or m.typetags[:8] != "sfffffff":
                raise ProtocolError(f"{a}: expected (s bone, 7 f px py pz qx qy qz qw), got ',{m.typetags}'")
            if m.args[0] == "Head":
                ops.append(["bone", m.args[0], *(float(x) for x in m.args[4:8])])
        elif a in _IGNORED_VMC or a.startswith("/VMC/"):
            return
        elif a.startswith("/faced/"):
            self._control(m)
        else:
            self.counters.count("osc_input", "unknown_address")
            self._rlog.warn("unknown_address", f"osc_input: unknown address {a!r} (allowed: /VMC/Ext/..., /faced/...)",
                            time.monotonic())

    def _control(self, m: osc.OscMessage) -> None:
        parts = m.address.strip("/").split("/")[1:]
        args = list(m.args)
        if parts in (["source", "enable"], ["source", "disable"]):
            if m.typetags != "s":
                raise ProtocolError(f"{m.address}: expected (s source name), got ',{m.typetags}'")
            req = {"cmd": f"source.{parts[1]}", "name": args[0]}
        elif parts in (["calibrate"], ["reload"]):
            if args:
                raise ProtocolError(f"{m.address}: takes no arguments, got ',{m.typetags}'")
            req = {"cmd": parts[0]}
        elif len(parts) == 2:
            req = {"cmd": "source.command", "name": parts[0], "command": parts[1], "args": {"args": args}}
        else:
            self.counters.count("osc_input", "unknown_address")
            self._rlog.warn("unknown_address", f"osc_input: unknown address {m.address!r} "
                            "(allowed: /faced/<source>/<command>, /faced/source/enable, ...)", time.monotonic())
            return
        reply = self.handle(req)
        if not reply.get("ok"):
            self._bad("control_errors", f"{m.address} {args!r}: {reply.get('error')}")


__all__ = ["OscInput"]
