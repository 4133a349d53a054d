"""faced.testing's free ports: outside the kernel's ephemeral range, never handed out twice,
and really free for both TCP and UDP when returned."""

from __future__ import annotations

import socket

from faced.testing import free_port, free_udp_port
from faced.testing_peers import _ephemeral_range


def test_ports_are_distinct_bindable_and_outside_the_ephemeral_range():
    low, high = _ephemeral_range()
    ports = [free_port() for _ in range(40)] + [free_udp_port() for _ in range(40)]
    assert len(set(ports)) == len(ports)
    assert not [p for p in ports if low <= p <= high]
    for p in ports[::8]:
        for kind in (socket.SOCK_STREAM, socket.SOCK_DGRAM):
            with socket.socket(socket.AF_INET, kind) as s:
                s.bind(("127.0.0.1", p))


def test_a_port_someone_holds_is_never_returned():
    # Another socket (not free_port's) holds a sixth of the pool: none of those may come back.
    held = []
    try:
        for port in range(20000, 22000):
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            try:
                s.bind(("127.0.0.1", port))
            except OSError:
                s.close()
                continue
            held.append(s)
        taken = {s.getsockname()[1] for s in held}
        assert len(taken) > 1500
        got = [free_port() for _ in range(300)]
        assert not taken.intersection(got)
    finally:
        for s in held:
            s.close()
