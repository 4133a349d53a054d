"""ZeroMQ endpoints on IPv6 (``tcp://[::1]:PORT``, as the docs and check-config allow): the
daemon binds them and faced's clients reach them (libzmq sockets are IPv4-only unless
ZMQ_IPV6 is set: the daemon retried 'No such device' every 2 s, and check-config, looking
the address up as the daemon binds it, refused it)."""

import socket

import pytest

from faced import config
from faced.client import Control
from faced.runtime.control import ControlServer
from faced.runtime.stats import Counters
from faced.testing import DaemonProcess, free_port
from support.net import has_ipv6_loopback


@pytest.mark.skipif(not has_ipv6_loopback(), reason="no IPv6 loopback here")
def test_the_daemon_serves_ipv6_loopback_endpoints():
    d = DaemonProcess()
    d.zmq_endpoint = f"tcp://[::1]:{free_port()}"
    d.control_endpoint = f"tcp://[::1]:{free_port()}"
    d.config_path.write_text(d.config_text())
    assert config.check_file(d.config_path) == []
    with d:
        assert d.ctl("status")["status"]["seq"] > 0
        with d.subscriber() as sub:
            assert sub.next_frame(timeout=5) is not None
        assert "cannot bind" not in d.log(), d.log()[-2000:]


def _ipv4_interface() -> str | None:
    """An interface with an IPv4 address (from /proc/net/route's interfaces and SIOCGIFADDR)."""
    import fcntl
    import struct
    for name in ("lo", *(line.split()[0] for line in open("/proc/net/route").read().splitlines()[1:])):
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            try:
                fcntl.ioctl(s.fileno(), 0x8915, struct.pack("256s", name.encode()[:15]))   # SIOCGIFADDR
                return name
            except OSError:
                continue
    return None


def _serve(endpoint: str, keys=None) -> ControlServer:
    sec, allowed = (keys.server_secret, str(keys.allowed)) if keys else ("", "")
    srv = ControlServer(lambda req: {"ok": True, "echo": req}, Counters(), endpoint, sec, allowed)
    srv.start()
    return srv


def test_ipv4_endpoints_stay_ipv4(keys):
    """ZMQ_IPV6 only for a bracketed IPv6 address: set on every socket, it bound ``*`` as
    ``[::]`` (open on IPv6 too) and reported 127.0.0.1 as [::ffff:127.0.0.1] in the log."""
    for host, bound in (("127.0.0.1", "127.0.0.1"), ("localhost", "127.0.0.1"), ("*", "0.0.0.0")):
        port = free_port()
        srv = _serve(f"tcp://{host}:{port}", keys if host == "*" else None)
        try:
            assert srv.bound == f"tcp://{bound}:{port}"
        finally:
            srv.stop()


def test_an_interface_name_binds_its_ipv4_address(keys):
    """``tcp://IFACE:PORT`` binds the interface's IPv4 address, as before ZMQ_IPV6: with it
    libzmq took the interface's IPv6 address (lo: [::1]) and IPv4 clients got nothing."""
    iface = _ipv4_interface()
    if iface is None:
        pytest.skip("no interface with an IPv4 address")
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        import fcntl
        import struct
        addr = socket.inet_ntoa(fcntl.ioctl(s.fileno(), 0x8915, struct.pack("256s", iface.encode()[:15]))[20:24])
    alice = keys.client("alice")
    port = free_port()
    srv = _serve(f"tcp://{iface}:{port}", keys)
    try:
        assert srv.bound == f"tcp://{addr}:{port}"
        with Control(f"tcp://{addr}:{port}", timeout=5.0, curve=alice) as c:
            assert c.request("status")["ok"]
    finally:
        srv.stop()
