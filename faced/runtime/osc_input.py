"""The OSC input: VMC from other tools and faced's own ``/faced/...`` control addresses.

Consumes UDP datagrams (OSC messages or bundles) on ``osc_input.host:port`` (39540 by
default, the VMC Assistant port); emits requests through one ``handle(request)``
callable (the engine's) and counts into one counters object, nothing else:

* ``/VMC/Ext/Blend/Val (s, f)``, ``/VMC/Ext/Blend/Apply`` and ``/VMC/Ext/Bone/Pos (s, 7 f)``
  for ``Head``: the VMC data of one datagram, in order, as one ``<external>.vmc`` request
  to the external source;
* ``/VMC/Ext/OK``, ``/VMC/Ext/T``, ``/VMC/Ext/Root/Pos``, other ``/VMC/...`` -> accepted, ignored;
* ``/faced/source/enable s``, ``/faced/source/disable s``, ``/faced/calibrate``,
  ``/faced/reload`` -> the same control commands as the control endpoint;
* ``/faced/<source>/<command> args...`` -> that source's command with ``{"args": [...]}``
  (e.g. ``/faced/rig/point f f``, ``/faced/constant/set s f``).

``/faced/...`` control is taken only from the senders in ``osc_input.control_from``
(loopback by default; addresses or CIDR networks); from anyone else it is refused and
counted (``control_refused``).  VMC data is taken from any sender that reaches the port,
so ``host = "0.0.0.0"`` lets tools on the LAN drive the external source without letting
them reconfigure the daemon.

Malformed or truncated packets, wrong argument types, unknown addresses and oversized
datagrams are counted (``status.counters.osc_input``) and logged at a limited rate with
what was wrong; nothing here can stop the tick loop.  Runs on its own thread; /faced/
control requests go through a bounded queue (the oldest is dropped and counted when it is
full) to a second thread, so a slow command never stops VMC data from being read.
Datagrams the kernel dropped because the socket buffer was full are counted too
(``kernel_drops``, from SO_RXQ_OVFL).  An input replaced by a reload hands over
(:meth:`OscInput.hand_over`, :class:`Carry`): its socket when the address stays, else the
datagrams left in its buffer, and its queued requests.
"""

from __future__ import annotations

import errno
import ipaddress
import logging
import math
import socket
import struct
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from faced.errors import DeviceError, ProtocolError
from faced.runtime.binds import permission_hint
from faced.runtime.stats import Counters, RateLimitedLog
from faced.wire import osc

log = logging.getLogger("faced.osc_input")

_IGNORED_VMC = ("/VMC/Ext/OK", "/VMC/Ext/T", "/VMC/Ext/Root/Pos")
_SO_RXQ_OVFL = getattr(socket, "SO_RXQ_OVFL", 40)   # Linux: cmsg with the socket's drop count
_CONTROL_QUEUE = 64

__all__ = ["Carry", "OscInput", "sender_allowed"]

_Network = ipaddress.IPv4Network | ipaddress.IPv6Network


def sender_allowed(host: str, networks: list[_Network]) -> bool:
    """Whether a datagram's sender address is in one of ``networks`` (IPv4-mapped IPv6
    senders, as a socket bound to ``::`` reports them, are compared as IPv4)."""
    try:
        ip = ipaddress.ip_address(host.split("%", 1)[0])
    except ValueError:
        return False
    if isinstance(ip, ipaddress.IPv6Address) and ip.ipv4_mapped is not None:
        ip = ip.ipv4_mapped
    return any(ip.version == n.version and ip in n for n in networks)


@dataclass
class Carry:
    """What an OSC input hands to the one replacing it (a reload that changes osc_input):
    its socket when the address stays (nothing in its buffer is lost, no datagram meets a
    closed port), else the datagrams left in its buffer; its queued /faced/ requests."""

    sock: socket.socket | None = None
    drops_seen: int = 0
    datagrams: list[tuple[bytes, Any]] = field(default_factory=list)
    requests: list[tuple[str, list[Any], dict[str, Any]]] = field(default_factory=list)


class OscInput:
    def __init__(self, handle: Callable[[Any], dict], counters: Counters, host: str, port: int,
                 max_datagram: int, external_source: str,
                 control_from: tuple[str, ...] | list[str] = ("127.0.0.1", "::1")) -> None:
        self.handle = handle
        self.counters = counters
        self.control_from = [ipaddress.ip_network(n, strict=False) for n in control_from]
        self.host, self.port = host, port
        self.max_datagram = max_datagram
        self.external_name = external_source
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._rlog = RateLimitedLog(log)
        self.bound_port: int | None = None
        self._requests: deque[tuple[str, list[Any], dict[str, Any]]] = deque(maxlen=_CONTROL_QUEUE)
        self._wake = threading.Event()
        self._worker: threading.Thread | None = None
        self._drops_seen = 0
        self._carried: deque[tuple[bytes, Any]] = deque()

    def start(self, carry: Carry | None = None) -> None:
        """Bind (or take ``carry``'s socket) and read; ``carry``'s datagrams and requests
        are handled first."""
        if carry is not None and carry.sock is not None:
            self._sock, self._drops_seen = carry.sock, carry.drops_seen
            carry.sock = None
        else:
            self._bind()
        self._sock.settimeout(0.1)
        self.bound_port = self._sock.getsockname()[1]
        if carry is not None:
            self.adopt(carry)
        self._thread = threading.Thread(target=self._run, name="faced-osc-in", daemon=True)
        self._thread.start()
        self._worker = threading.Thread(target=self._work, name="faced-osc-control", daemon=True)
        self._worker.start()

    def adopt(self, carry: Carry) -> None:
        """Take over another input's leftovers (its datagrams are read before new ones)."""
        self._carried.extend(carry.datagrams)
        for r in carry.requests:
            self._queue(*r)
        carry.datagrams, carry.requests = [], []

    def _bind(self) -> None:
        fam = socket.AF_INET6 if ":" in self.host else socket.AF_INET
        self._sock = socket.socket(fam, socket.SOCK_DGRAM)
        try:
            self._sock.bind((self.host, self.port))
        except OSError as err:
            self._sock.close()
            hint = ("another VMC tool or faced running? change osc_input.port" if err.errno == errno.EADDRINUSE else
                    permission_hint(err.errno, self.port, "osc_input.port") or
                    "osc_input.host must be an address of this machine: 127.0.0.1, ::1, 0.0.0.0 (all) or "
                    "one of its interfaces")
            raise DeviceError(f"osc_input: cannot listen on {self.host}:{self.port}: {err.strerror} ({hint})"
                              ) from err
        try:
            self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
            self._sock.setsockopt(socket.SOL_SOCKET, _SO_RXQ_OVFL, 1)
        except OSError:
            pass  # not Linux: no drop count

    def stop(self) -> None:
        self._halt(2.0)
        self._sock.close()

    def _halt(self, worker_s: float) -> None:
        self._stop.set()
        self._wake.set()
        if self._thread is not None:
            self._thread.join(2.0)
        if self._worker is not None:
            self._worker.join(worker_s)

    def hand_over(self, keep_socket: bool) -> Carry:
        """Stop reading and hand what this input holds to its replacement: the socket
        (``keep_socket``: the same address) or the datagrams left in its buffer, and the
        queued /faced/ requests (one running finishes on this input's worker)."""
        self._halt(0.5)
        carry = Carry(requests=self._take_requests())
        carry.datagrams = list(self._carried)
        if keep_socket:
            carry.sock, carry.drops_seen = self._sock, self._drops_seen
            return carry
        self._sock.setblocking(False)
        while True:
            try:
                data, anc, _flags, addr = self._sock.recvmsg(self.max_datagram + 1, 64)
            except OSError:
                break
            self._count_kernel_drops(anc)
            carry.datagrams.append((data, addr))
        self._sock.close()
        return carry

    def _take_requests(self) -> list[tuple[str, list[Any], dict[str, Any]]]:
        out = []
        while True:
            try:
                out.append(self._requests.popleft())
            except IndexError:
                return out

    def _bad(self, kind: str, msg: str) -> None:
        self.counters.count("osc_input", kind)
        self.counters.count("osc_input", "errors")
        self._rlog.warn(kind, f"osc_input: {msg}", time.monotonic())

    def _run(self) -> None:
        while not self._stop.is_set():
            while self._carried and not self._stop.is_set():   # a replaced input's, first
                self._take(*self._carried.popleft())
            try:
                data, anc, _flags, addr = self._sock.recvmsg(self.max_datagram + 1, 64)
            except TimeoutError:
                continue
            except OSError as err:
                if self._stop.is_set():
                    return
                self._bad("socket_errors", f"receive failed: {err}")
                continue
            self._count_kernel_drops(anc)
            self._take(data, addr)

    def _take(self, data: bytes, addr: Any) -> None:
        self.counters.count("osc_input", "datagrams")
        if len(data) > self.max_datagram:
            self._bad("oversized", f"datagram from {addr[0]}:{addr[1]} is larger than "
                      f"osc_input.max_datagram = {self.max_datagram} bytes; dropped")
            return
        try:
            self.handle_datagram(data, addr)
        except Exception as err:  # the input keeps reading
            log.exception("osc_input: datagram from %s failed", addr[0])
            self._bad("internal_errors", f"datagram from {addr[0]}:{addr[1]}: {type(err).__name__}: {err}")

    def _count_kernel_drops(self, anc: list[tuple[int, int, bytes]]) -> None:
        for level, kind, data in anc:
            if level == socket.SOL_SOCKET and kind == _SO_RXQ_OVFL and len(data) >= 4:
                total = struct.unpack("=I", data[:4])[0]
                if total > self._drops_seen:
                    n, self._drops_seen = total - self._drops_seen, total
                    self._bad("kernel_drops", f"{n} datagram(s) dropped by the kernel: the socket buffer was "
                              "full (a sender faster than faced reads)")
                    if n > 1:
                        self.counters.count("osc_input", "kernel_drops", n - 1)
                        self.counters.count("osc_input", "errors", n - 1)

    def _work(self) -> None:
        """Runs queued /faced/ control requests, one at a time."""
        while not self._stop.is_set():
            self._wake.wait(0.2)
            self._wake.clear()
            while not self._stop.is_set():
                try:
                    address, args, req = self._requests.popleft()
                except IndexError:   # empty (or a hand-over took the rest)
                    break
                try:
                    reply = self.handle(req)
                except Exception as err:  # noqa: BLE001 - the worker keeps going
                    reply = {"ok": False, "error": f"internal error: {type(err).__name__}: {err}"}
                if not reply.get("ok"):
                    self._bad("control_errors", f"{address} {args!r}: {reply.get('error')}")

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
                if m.address.startswith("/faced/") and not sender_allowed(str(addr[0]), self.control_from):
                    self._bad("control_refused", f"{m.address} from {addr[0]}:{addr[1]} refused: that sender is "
                              "not in osc_input.control_from (" + ", ".join(map(str, self.control_from)) + ")")
                    continue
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
            # the spec: receivers ignore surplus arguments; the first two must be (s, f)
            if m.typetags[:1] != "s" or m.typetags[1:2] not in ("f", "d", "i"):
                raise ProtocolError(f"{a}: expected arguments (s name, f value), got type tags "
                                    f"',{m.typetags}' {list(m.args)!r}")
            value = float(m.args[1])
            if not math.isfinite(value):
                raise ProtocolError(f"{a}: {m.args[0]!r}: got {value}; allowed: a finite number (0..1; "
                                    "others are clamped)")
            ops.append(["blend", m.args[0], min(1.0, max(0.0, value))])
        elif a == "/VMC/Ext/Blend/Apply":
            ops.append(["apply"])
        elif a == "/VMC/Ext/Bone/Pos":
            if m.typetags[:8] != "sfffffff":   # surplus arguments after the 7 floats are ignored
                raise ProtocolError(f"{a}: expected (s bone, 7 f px py pz qx qy qz qw), got ',{m.typetags}'")
            if m.args[0] == "Head":
                q = [float(x) for x in m.args[4:8]]
                norm = math.sqrt(sum(x * x for x in q)) if all(math.isfinite(x) for x in q) else math.nan
                if not (math.isfinite(norm) and norm > 1e-6):
                    raise ProtocolError(f"{a}: 'Head': got the quaternion {tuple(q)!r}; allowed: a finite "
                                        "non-zero rotation quaternion (qx, qy, qz, qw)")
                ops.append(["bone", m.args[0], *(x / norm for x in q)])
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
            if m.typetags:   # '/faced/reload s path' reloaded the daemon's own file, silently
                raise ProtocolError(f"{m.address}: takes no arguments, got ',{m.typetags}' {args!r} (a reload "
                                    "of another file: the control endpoint's reload {path})")
            req = {"cmd": parts[0]}
        elif len(parts) == 2 and parts[0] != "source":
            req = {"cmd": "source.command", "name": parts[0], "command": parts[1], "args": {"args": args}}
        else:
            self.counters.count("osc_input", "unknown_address")
            self._rlog.warn("unknown_address", f"osc_input: unknown address {m.address!r} "
                            "(allowed: /faced/<source>/<command>, /faced/source/enable, ...)", time.monotonic())
            return
        self._queue(m.address, args, req)

    def _queue(self, address: str, args: list[Any], req: dict[str, Any]) -> None:
        if len(self._requests) == _CONTROL_QUEUE:
            self._bad("control_dropped", f"{address}: more than {_CONTROL_QUEUE} control requests waiting; "
                      "the oldest was dropped")
        self._requests.append((address, args, req))
        self._wake.set()
