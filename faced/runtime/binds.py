"""Why a bind was refused, in words a user can act on (the OSC input, the control
endpoint, the ZeroMQ sink, ``faced view``).

A port below ``net.ipv4.ip_unprivileged_port_start`` (1024 unless changed) needs root or
the CAP_NET_BIND_SERVICE capability: binding it otherwise fails with EACCES, which is not
a wrong host or a port in use.
"""

from __future__ import annotations

import errno
from pathlib import Path

__all__ = ["first_unprivileged_port", "ipv6", "permission_hint"]


def first_unprivileged_port() -> int:
    """The lowest port anyone may bind (Linux's sysctl; 1024 elsewhere)."""
    try:
        return int(Path("/proc/sys/net/ipv4/ip_unprivileged_port_start").read_text().strip())
    except (OSError, ValueError):
        return 1024


def permission_hint(err_no: int | None, port: int | str | None, option: str) -> str | None:
    """The hint for a bind refused with EACCES (None for any other error): a privileged
    port, or a policy of the system."""
    if err_no != errno.EACCES:
        return None
    try:
        number = int(str(port))
    except ValueError:
        number = -1
    low = first_unprivileged_port()
    if 0 < number < low:
        return (f"ports below {low} are privileged: give {option} a port of {low} or above, or run faced "
                "with CAP_NET_BIND_SERVICE (AmbientCapabilities=CAP_NET_BIND_SERVICE in its systemd unit)")
    return f"the system refuses this bind (a security policy?); change {option}"


def ipv6(endpoint: str) -> int:
    """ZMQ_IPV6 for a socket binding or connecting ``endpoint``: 1 only for an IPv6 address in
    brackets (``tcp://[::1]:PORT``, which libzmq refuses without it).  Set for every endpoint,
    it made libzmq take everything else as IPv6 too: an interface name bound its IPv6 address
    (``tcp://eth0:PORT`` no longer reached over IPv4, ``tcp://lo:PORT`` bound ``[::1]``),
    ``*`` bound ``[::]`` (open on IPv6 too, past an IPv4-only firewall), ``127.0.0.1`` was
    reported as ``[::ffff:127.0.0.1]``, and a client's host name went to its IPv6 address only."""
    scheme, _, rest = endpoint.partition("://")
    return int(scheme in ("tcp", "ws") and rest.startswith("["))
