"""Which parts of a config would collide at run time (``faced check-config``, ``load``).

* Two ZeroMQ binds (the control endpoint, the zmq sinks' endpoints) on one TCP port clash
  when their addresses overlap: the same address (``localhost`` is 127.0.0.1, as libzmq
  resolves it) or a wildcard (``*``, ``0.0.0.0``, ``[::]``) beside any address of its
  family; ``127.0.0.1`` and ``127.0.0.2`` do not, nor do ephemeral ports (``*``, ``0``).
* A VMC or Live Link sink's target reaches faced's own OSC input (UDP) when its port is
  the input's and the address is one the input's socket receives: the input's own address,
  or, for an input on ``0.0.0.0`` / ``::``, any address of this machine (a loopback
  address, an interface's, the host's own name).  A target in the other address family
  than a specific input address does not.
* TCP and UDP never clash: the OSC input and a ZeroMQ bind may share a number.
* An endpoint libzmq cannot parse (``tcp://127.0.0.1:xx``, ``bogus://x``) is refused as such
  (:func:`endpoint_problem`), not as a remote address.
* ``faced check-config`` also looks the hosts up (:func:`check_hosts`): a sink target whose
  name does not resolve, an OSC input or ZeroMQ bind address this machine cannot bind
  (``nohost.invalid`` passed, and the daemon then retried it every 2 s).  Loading a config
  (the daemon's start, a reload) does not: a name may resolve later, and the daemon retries.
  Only a name the resolver says does not exist is a problem: the lookups run at once and
  wait LOOKUP_S (3 s) in all, and one failing for now or unanswered (no network) passes.

Resolution follows what the daemon does: the sinks take ``getaddrinfo``'s first answer;
names other than ``localhost`` and this host's own are not looked up (no DNS here), and
are compared as written.
"""

from __future__ import annotations

import ipaddress
import socket
import threading
import time
from typing import Any

from faced.errors import ConfigError

__all__ = ["LOOKUP_S", "check_collisions", "check_hosts", "endpoint_problem", "reaches", "tcp_clash"]

_Addr = tuple[int, str]   # (family, address) or (0, name as written)


def _resolve(host: str) -> _Addr:
    host = host.strip("[]")
    try:
        ip = ipaddress.ip_address(host.split("%", 1)[0])
        return (socket.AF_INET6 if ip.version == 6 else socket.AF_INET, str(ip))
    except ValueError:
        pass
    if host.lower() in ("localhost", socket.gethostname().lower()):
        try:
            fam, _, _, _, sa = socket.getaddrinfo(host, None, type=socket.SOCK_DGRAM)[0]
            return (int(fam), str(sa[0]))
        except OSError:
            pass
    return (0, host.lower())


def _wildcard(addr: _Addr) -> bool:
    return addr[1] in ("0.0.0.0", "::")


def _local(addr: _Addr) -> bool:
    """An address of this machine (a socket can bind it)."""
    fam, a = addr
    if fam == 0:
        return False
    if ipaddress.ip_address(a).is_loopback or _wildcard(addr):
        return True
    try:
        with socket.socket(fam, socket.SOCK_DGRAM) as s:
            s.bind((a, 0))
        return True
    except OSError:
        return False


def reaches(target_host: str, input_host: str) -> bool:
    """Whether a datagram to ``target_host`` is received by a socket bound to
    ``input_host`` (on the same port)."""
    t, i = _resolve(target_host), _resolve(input_host)
    if t == i:
        return True
    if not _wildcard(i) or t[0] == 0:
        return False
    if i[1] == "::":   # Linux's default dual stack: IPv4 reaches it too
        return _local(t)
    return t[0] == socket.AF_INET and _local(t)


def endpoint_problem(endpoint: str) -> str | None:
    """What is allowed, when ``endpoint`` is no ZeroMQ bind endpoint libzmq could bind
    (``tcp://127.0.0.1:xx`` passed check-config and then failed every bind); None if it is."""
    allowed = ("a ZeroMQ endpoint: tcp://HOST:PORT (PORT 1..65535, or * for any free one; IPv6 as "
               "tcp://[::1]:PORT) or ipc://PATH")
    scheme, sep, rest = endpoint.partition("://")
    if not sep or scheme not in ("tcp", "ipc", "inproc") or not rest:
        return allowed
    if scheme != "tcp":
        return None
    host, colon, port = rest.rpartition(":")
    if not colon or not host:
        return allowed
    if port != "*" and not (port.isdigit() and 0 <= int(port) <= 65535):   # libzmq took 70000 as 4464
        return allowed
    return None


def _tcp(endpoint: str) -> tuple[_Addr, str] | None:
    if not endpoint.startswith("tcp://"):
        return None
    host, _, port = endpoint[6:].rpartition(":")
    if port in ("*", "!", "0", ""):
        return None   # an ephemeral port: never the same twice
    return ((socket.AF_INET, "0.0.0.0") if host == "*" else _resolve(host)), port


def tcp_clash(a: str, b: str) -> bool:
    """Whether two ZeroMQ bind endpoints cannot both be bound."""
    if not (a.startswith("tcp://") and b.startswith("tcp://")):
        return a == b   # ipc:// paths, inproc:// names: the same string
    pa, pb = _tcp(a), _tcp(b)
    if pa is None or pb is None or pa[1] != pb[1]:
        return False
    (fa, ha), (fb, hb) = pa[0], pb[0]
    if (fa, ha) == (fb, hb):
        return True
    if "::" in (ha, hb):
        return True   # dual stack
    return ha == "0.0.0.0" and fb == socket.AF_INET or hb == "0.0.0.0" and fa == socket.AF_INET


def check_collisions(control: Any, osc: Any, snks: dict[str, Any], errors: list[ConfigError]) -> None:
    """Two parts of the daemon binding one endpoint (the second could never bind), and a
    sink sending to the daemon's own OSC input (it would take its frames back as VMC input,
    the external layer over every other)."""
    binds: list[tuple[str, str]] = [(control.endpoint, "control.endpoint")] \
        if control is not None and control.enabled else []
    for name, spec in snks.items():
        for i, ep in enumerate(spec.options.endpoints if spec.kind == "zmq" else []):
            other = next(((e, where) for e, where in binds if tcp_clash(e, ep)), None)
            if other is not None:
                what = "it" if other[0] == ep else f"{other[0]!r}, the same port"
                errors.append(ConfigError(f"sinks.{name}.endpoints[{i}]", ep,
                                          f"an endpoint nothing else binds ({other[1]} binds {what})"))
            binds.append((ep, f"sinks.{name}.endpoints[{i}]"))
    if osc is None or not osc.enabled:
        return
    for name, spec in snks.items():
        for i, target in enumerate(spec.options.targets if spec.kind in ("vmc", "livelink") else []):
            host, _, port = str(target).rpartition(":")
            if port == str(osc.port) and reaches(host, osc.host):
                errors.append(ConfigError(f"sinks.{name}.targets[{i}]", target,
                                          f"a receiver's address, not faced's own OSC input (osc_input.port = "
                                          f"{osc.port}): the daemon would take its own frames back as input"))


_HERE = "an address of this machine: 127.0.0.1, ::1, 0.0.0.0 (all) or one of its interfaces"


#: How long check-config waits for all its name lookups together.  A resolver that does not
#: answer (no network, a DNS server down) took glibc's 10 s per name, one name after another,
#: and its "Temporary failure" refused a config the daemon runs (it retries the name).
LOOKUP_S = 3.0
#: The answers that say a name does not exist (others say the lookup could not be made).
_NO_SUCH_NAME = {socket.EAI_NONAME, getattr(socket, "EAI_NODATA", socket.EAI_NONAME)}


def _lookup_all(hosts: set[str], timeout: float = LOOKUP_S) -> dict[str, Any]:
    """getaddrinfo (UDP) for every host at once, each on a daemon thread: its answers, its
    socket.gaierror, or None when it did not answer within ``timeout`` (all together)."""
    out: dict[str, Any] = {}

    def one(host: str) -> None:
        try:
            out[host] = socket.getaddrinfo(host, 0, type=socket.SOCK_DGRAM)
        except socket.gaierror as err:
            out[host] = err

    threads = [threading.Thread(target=one, args=(h,), name="faced-lookup", daemon=True) for h in sorted(hosts)]
    for t in threads:
        t.start()
    deadline = time.monotonic() + timeout
    for t in threads:
        t.join(max(0.0, deadline - time.monotonic()))
    return {h: out.get(h) for h in hosts}


def _no_such_name(answer: Any) -> str | None:
    """The resolver's words when ``answer`` says the name does not exist; None otherwise (it
    resolved, or the lookup failed for now or got no answer in time: the daemon retries it)."""
    if isinstance(answer, socket.gaierror) and answer.errno in _NO_SUCH_NAME:
        return str(answer.strerror)
    return None


def _bind_problem(host: str, answer: Any) -> str | None:
    """Why a UDP socket cannot bind ``host`` here, as the OSC input binds it (``answer``: its
    lookup's); None if it can or the lookup got no answer."""
    gone = _no_such_name(answer)
    if gone:
        return f"{_HERE} (the name does not resolve: {gone})"
    if not isinstance(answer, list) or not answer:
        return None
    fam, _, _, _, sa = answer[0]
    try:
        with socket.socket(fam, socket.SOCK_DGRAM) as s:
            s.bind(sa)
    except OSError as err:
        return f"{_HERE} ({err.strerror})"
    return None


def _zmq_bind_problem(endpoint: str) -> str | None:
    """Why libzmq cannot bind ``endpoint``'s address (tried on a free port); None if it can."""
    import zmq

    from faced.runtime.binds import ipv6

    if not endpoint.startswith("tcp://"):
        return None
    host = endpoint[6:].rpartition(":")[0]
    if host == "*":
        return None
    sock: zmq.Socket[bytes] = zmq.Context.instance().socket(zmq.PUB)
    try:
        sock.setsockopt(zmq.LINGER, 0)
        sock.setsockopt(zmq.IPV6, ipv6(endpoint))   # as the daemon's sockets
        sock.bind(f"tcp://{host}:0")
    except zmq.ZMQError as err:
        return f"tcp://HOST:PORT with HOST {_HERE}, or * ({err.strerror})"
    finally:
        sock.close(0)
    return None


def check_hosts(control: Any, osc: Any, snks: dict[str, Any]) -> list[ConfigError]:
    """The hosts of a valid config looked up here: sink targets that do not resolve, bind
    addresses (the OSC input, the control endpoint, the zmq sinks' endpoints) this machine
    cannot bind.  ``faced check-config`` reports them; the daemon would retry them.  A name
    whose lookup fails for now or is not answered within LOOKUP_S is not a problem."""
    errors: list[ConfigError] = []
    targets = [(f"sinks.{name}.targets[{i}]", str(target)) for name, spec in snks.items()
               for i, target in enumerate(spec.options.targets if spec.kind in ("vmc", "livelink") else [])]
    use_osc = osc is not None and osc.enabled
    answers = _lookup_all({t.rpartition(":")[0].strip("[]") for _, t in targets}
                          | ({osc.host.strip("[]")} if use_osc else set()))
    if use_osc:
        problem = _bind_problem(osc.host, answers[osc.host.strip("[]")])
        if problem:
            errors.append(ConfigError("osc_input.host", osc.host, problem))
    binds = [("control.endpoint", control.endpoint)] if control is not None and control.enabled else []
    for name, spec in snks.items():
        binds += [(f"sinks.{name}.endpoints[{i}]", ep) for i, ep in
                  enumerate(spec.options.endpoints if spec.kind == "zmq" else [])]
    for path, ep in binds:
        problem = _zmq_bind_problem(ep)
        if problem:
            errors.append(ConfigError(path, ep, problem))
    for path, target in targets:
        gone = _no_such_name(answers[target.rpartition(":")[0].strip("[]")])
        if gone:
            errors.append(ConfigError(path, target, f"host:port whose host resolves (here: {gone})"))
    return errors
