"""sd_notify readiness, status and watchdog through a NOTIFY_SOCKET the test owns."""

import os
import signal
import socket
import time

from faced.testing import DaemonProcess


def _collect(sock, seconds, until=None):
    msgs = []
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        sock.settimeout(max(0.01, deadline - time.monotonic()))
        try:
            data = sock.recv(4096).decode()
        except TimeoutError:
            break
        msgs.append(data)
        if until and until(msgs):
            break
    return msgs


def test_ready_watchdog_reload_and_stopping(tmp_path):
    path = str(tmp_path / "notify.sock")
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sock.bind(path)
    try:
        env = {"NOTIFY_SOCKET": path, "WATCHDOG_USEC": "400000"}  # ping expected every 0.2 s
        with DaemonProcess(env=env) as d:
            msgs = _collect(sock, 5.0, until=lambda m: sum("WATCHDOG=1" in x for x in m) >= 3)
            ready = [m for m in msgs if "READY=1" in m]
            assert ready, msgs
            assert f"MAINPID={d.proc.pid}" in ready[0]
            assert "STATUS=" in ready[0]
            assert sum("WATCHDOG=1" in m for m in msgs) >= 3
            d.signal(signal.SIGHUP)
            msgs = _collect(sock, 5.0, until=lambda m: any("READY=1" in x for x in m))
            assert any("RELOADING=1" in m and "MONOTONIC_USEC=" in m for m in msgs), msgs
            assert any("READY=1" in m for m in msgs), msgs
            assert d.stop() == 0
            msgs = _collect(sock, 1.0)
            assert any("STOPPING=1" in m for m in msgs), msgs
    finally:
        sock.close()
        os.unlink(path)
