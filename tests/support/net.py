"""What this machine's network offers the tests."""

from __future__ import annotations

import socket

__all__ = ["has_ipv6_loopback"]


def has_ipv6_loopback() -> bool:
    """``::1`` can be bound (IPv6 is not switched off here)."""
    try:
        with socket.socket(socket.AF_INET6, socket.SOCK_DGRAM) as s:
            s.bind(("::1", 0))
        return True
    except OSError:
        return False
