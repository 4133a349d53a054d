"""check-config's address clashes against what the kernel does: for each pair, the verdict
(``tcp_clash``, ``reaches``, and ``config.load``'s errors) is the one a real bind or a real
datagram gives.  It said 127.0.0.1 and localhost (or 0.0.0.0) on one TCP port were fine (the
second bind then failed forever at run time), that a VMC target on 127.0.0.2 or ::1 fed an
input on 127.0.0.1 (it does not), and that one aimed at this host's own name or interface
address did not feed an input on 0.0.0.0 (it does)."""

from __future__ import annotations

import select
import socket

import pytest
import zmq

from faced import config
from faced.config_clash import reaches, tcp_clash
from faced.errors import ConfigErrors
from faced.testing import free_port
from support.net import has_ipv6_loopback


def _interface_address() -> str | None:
    """A non-loopback address of this machine (the one a route out uses), if any."""
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.connect(("192.0.2.7", 9))   # no packet is sent: connect only picks the source address
            addr = str(s.getsockname()[0])
    except OSError:
        return None
    return None if addr.startswith("127.") else addr


def _received(input_host: str, target_host: str) -> bool:
    """Whether a datagram sent to target_host reaches a socket bound to input_host (same port)."""
    fam = socket.AF_INET6 if ":" in input_host else socket.AF_INET
    with socket.socket(fam, socket.SOCK_DGRAM) as rx:
        rx.bind((input_host, 0))
        port = rx.getsockname()[1]
        try:
            info = socket.getaddrinfo(target_host, port, type=socket.SOCK_DGRAM)[0]   # as the vmc sink resolves
        except OSError:
            pytest.skip(f"{target_host} does not resolve here")
        with socket.socket(info[0], socket.SOCK_DGRAM) as tx:
            try:
                tx.sendto(b"x", info[4])
            except OSError:
                return False
        return bool(select.select([rx], [], [], 1.0)[0])


_UDP = [("127.0.0.1", "127.0.0.1"), ("127.0.0.1", "localhost"), ("127.0.0.1", "127.0.0.2"),
        ("0.0.0.0", "127.0.0.2"), ("0.0.0.0", "localhost"), ("0.0.0.0", socket.gethostname()),
        ("127.0.0.1", "::1"), ("::1", "127.0.0.1"), ("::1", "::1"), ("0.0.0.0", "::1"), ("::", "127.0.0.1"),
        ("0.0.0.0", "<interface>"), ("127.0.0.1", "<interface>")]


@pytest.mark.parametrize("input_host, target_host", _UDP, ids=[f"{a}<-{b}" for a, b in _UDP])
def test_a_target_reaches_the_osc_input_as_the_kernel_says(input_host, target_host):
    if target_host == "<interface>":
        target_host = _interface_address() or pytest.skip("no non-loopback address")
    if ":" in input_host + target_host and not has_ipv6_loopback():
        pytest.skip("no IPv6 loopback")
    truth = _received(input_host, target_host)
    assert reaches(target_host, input_host) == truth, (input_host, target_host, truth)
    port = free_port()
    target = f"[{target_host}]:{port}" if ":" in target_host else f"{target_host}:{port}"
    user = {"osc_input": {"host": input_host, "port": port}, "sinks": {"vmc": {"targets": [target]}}}
    if input_host in ("0.0.0.0", "::"):
        user["osc_input"]["control_from"] = ["127.0.0.1"]
    try:
        config.load(user=user)
        refused = []
    except ConfigErrors as err:
        refused = [e for e in err.errors if e.path == "sinks.vmc.targets[0]"]
        assert refused or not truth, str(err)
    assert bool(refused) == truth, (input_host, target_host, [str(e) for e in refused])


def _both_bind(a: str, b: str) -> bool:
    ctx = zmq.Context.instance()
    with ctx.socket(zmq.PUB) as s1, ctx.socket(zmq.PUB) as s2:
        s1.setsockopt(zmq.LINGER, 0)
        s2.setsockopt(zmq.LINGER, 0)
        s1.bind(a)
        try:
            s2.bind(b)
            return True
        except zmq.ZMQError:
            return False


_TCP = [("127.0.0.1", "localhost"), ("0.0.0.0", "127.0.0.1"), ("*", "127.0.0.1"), ("127.0.0.1", "*"),
        ("127.0.0.1", "127.0.0.2"), ("127.0.0.1", "127.0.0.1")]


@pytest.mark.parametrize("a, b", _TCP, ids=[f"{a}+{b}" for a, b in _TCP])
def test_two_zmq_binds_clash_as_libzmq_says(a, b):
    port = free_port()
    ea, eb = f"tcp://{a}:{port}", f"tcp://{b}:{port}"
    truth = not _both_bind(ea, eb)
    assert tcp_clash(ea, eb) == truth and tcp_clash(eb, ea) == truth, (ea, eb, truth)
    assert not tcp_clash(f"tcp://{a}:*", f"tcp://{b}:*")   # ephemeral ports


def test_the_clashes_are_named_by_load():
    port = free_port()
    with pytest.raises(ConfigErrors) as ei:
        config.load(user={"control": {"endpoint": f"tcp://127.0.0.1:{port}"},
                          "sinks": {"zmq": {"endpoints": [f"tcp://localhost:{port}"]}}})
    (err,) = ei.value.errors
    assert str(err) == (f"sinks.zmq.endpoints[0]: got 'tcp://localhost:{port}'; allowed: an endpoint nothing "
                        f"else binds (control.endpoint binds 'tcp://127.0.0.1:{port}', the same port)")
    # TCP and UDP on one number do not clash: the OSC input beside the control endpoint and the zmq sink
    config.load(user={"control": {"endpoint": f"tcp://127.0.0.1:{port}"}, "osc_input": {"port": port},
                      "sinks": {"zmq": {"endpoints": [f"tcp://127.0.0.1:{port + 1}"]},
                                "vmc": {"targets": [f"127.0.0.1:{port + 1}"]}}})


_ENDPOINTS = ["tcp://127.0.0.1:xx", "bogus://x", "tcp://127.0.0.1:70000", "tcp://127.0.0.1", "tcp://::1:*",
              "tcp://127.0.0.1:*", "tcp://[::1]:*", "ipc:///tmp/faced-test-clash.sock", "tcp://localhost:*"]


@pytest.mark.parametrize("endpoint", _ENDPOINTS)
def test_an_endpoint_libzmq_cannot_bind_is_refused_as_such(endpoint):
    """``tcp://127.0.0.1:xx`` passed check-config (the daemon then failed every bind, and a
    reload to it said ok); ``bogus://x`` was refused as 'reachable from other machines'."""
    ctx = zmq.Context.instance()
    with ctx.socket(zmq.REP) as s:
        s.setsockopt(zmq.LINGER, 0)
        s.setsockopt(zmq.IPV6, 1)
        try:
            s.bind(endpoint)
            binds = True
        except zmq.ZMQError:
            binds = False
    binds = binds and not endpoint.endswith(":70000")   # libzmq binds port 70000 - 65536 = 4464: refused
    for user, path in [({"control": {"endpoint": endpoint}}, "control.endpoint"),
                       ({"sinks": {"zmq": {"endpoints": [endpoint]}}}, "sinks.zmq.endpoints[0]")]:
        try:
            config.load(user=user)
            problems = []
        except ConfigErrors as err:
            problems = [str(e) for e in err.errors]
        if binds:
            assert problems == [], problems
        else:
            assert problems == [f"{path}: got {endpoint!r}; allowed: a ZeroMQ endpoint: tcp://HOST:PORT (PORT "
                                "1..65535, or * for any free one; IPv6 as tcp://[::1]:PORT) or ipc://PATH"], problems
