"""An OSC input that cannot listen says why: a port in use points at the port, a host that
is not this machine's (a typo, an address of another machine) at osc_input.host.  Either
way it is counted and the daemon publishes."""

import socket

import pytest

from faced.testing import DaemonProcess


@pytest.mark.parametrize("host, says, not_says", [
    ("192.0.2.1", "osc_input.host must be an address of this machine", "change osc_input.port"),
    ("127.0.0.1", "another VMC tool or faced running? change osc_input.port", "osc_input.host must be"),
], ids=["foreign-host", "port-in-use"])
def test_the_bind_error_names_what_to_change(host, says, not_says):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as busy:
        busy.bind(("127.0.0.1", 0))
        port = busy.getsockname()[1]
        with DaemonProcess(extra=f'[osc_input]\nhost = "{host}"\nport = {port}\n') as d, \
                d.subscriber(("frame", "status")) as sub:
            st = sub.next_status(timeout=5.0)
            assert st is not None and st["counters"]["engine"]["osc_bind_errors"] >= 1, st
            line = next(ln for ln in d.log().splitlines() if f"cannot listen on {host}:{port}" in ln)
            assert says in line and not_says not in line, line
            a = sub.next_frame(timeout=2.0)["seq"]
            assert sub.next_frame(timeout=2.0)["seq"] == a + 1


def _unprivileged() -> tuple[str, ...]:
    """A prefix that runs the daemon without the right to bind ports below 1024."""
    import os
    import shutil

    from faced.runtime.binds import first_unprivileged_port

    if first_unprivileged_port() != 1024:
        pytest.skip("net.ipv4.ip_unprivileged_port_start is not 1024 here")

    if os.geteuid() != 0:
        return ()
    if shutil.which("setpriv") is None:
        pytest.skip("root without setpriv: cannot drop CAP_NET_BIND_SERVICE")
    return ("setpriv", "--bounding-set", "-net_bind_service")


def test_a_privileged_port_is_named_as_such():
    """Port 1 without CAP_NET_BIND_SERVICE: the hint said 'osc_input.host must be an address
    of this machine' (the host was right); the ZeroMQ sink gave no hint."""
    extra = '[osc_input]\nport = 1\n[sinks.zmq2]\nkind = "zmq"\nendpoints = ["tcp://127.0.0.1:2"]\n'
    with DaemonProcess(extra=extra, prefix=_unprivileged()) as d, d.subscriber(("frame", "status")) as sub:
        st = sub.next_status(timeout=5.0)
        assert st is not None and st["counters"]["engine"]["osc_bind_errors"] >= 1, st
        log = d.log().splitlines()
        line = next(ln for ln in log if "cannot listen on 127.0.0.1:1" in ln)
        assert "Permission denied (ports below 1024 are privileged: give osc_input.port a port of 1024 or " \
               "above, or run faced with CAP_NET_BIND_SERVICE" in line and "osc_input.host" not in line, line
        line = next(ln for ln in log if "cannot bind 'tcp://127.0.0.1:2'" in ln)
        assert "(ports below 1024 are privileged: give sinks.zmq2.endpoints a port of 1024" in line, line
        a = sub.next_frame(timeout=2.0)["seq"]
        assert sub.next_frame(timeout=2.0)["seq"] == a + 1


def test_faced_view_on_a_privileged_port_names_the_port():
    import subprocess
    import sys

    proc = subprocess.run([*_unprivileged(), sys.executable, "-m", "faced", "view", "--port", "3"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2, proc.stderr
    assert "--port: got 3; allowed: a port faced may bind (ports below 1024 are " \
           "privileged" in proc.stderr and "--host" not in proc.stderr, proc.stderr
