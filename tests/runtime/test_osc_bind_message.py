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
