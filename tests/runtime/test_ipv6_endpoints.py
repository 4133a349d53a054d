"""ZeroMQ endpoints on IPv6 (``tcp://[::1]:PORT``, as the docs and check-config allow): the
daemon binds them and faced's clients reach them (libzmq sockets are IPv4-only unless
ZMQ_IPV6 is set: the daemon retried 'No such device' every 2 s, and check-config, looking
the address up as the daemon binds it, refused it)."""

import socket

import pytest

from faced import config
from faced.testing import DaemonProcess, free_port


def _has_ipv6_loopback() -> bool:
    try:
        with socket.socket(socket.AF_INET6, socket.SOCK_STREAM) as s:
            s.bind(("::1", 0))
        return True
    except OSError:
        return False


@pytest.mark.skipif(not _has_ipv6_loopback(), reason="no IPv6 loopback here")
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
