"""The systemd watchdog pings come from the tick loop: they stop while the loop stalls
(and the main thread goes on), and come back with it.

The stall is real: the tick thread blocks (faced/runtime/loop.py, FACED_DEBUG_STALL_FILE)
as a hung tick would; sd_notify datagrams go to an AF_UNIX socket the test owns."""

from __future__ import annotations

import os
import socket
import time

from faced.testing import DaemonProcess


class NotifySocket:
    def __init__(self, path: str) -> None:
        self.path = path
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self.sock.bind(path)

    def collect(self, seconds: float, until=None) -> list[str]:
        """Datagrams for ``seconds`` (or until ``until(msgs)``)."""
        msgs: list[str] = []
        deadline = time.monotonic() + seconds
        while (left := deadline - time.monotonic()) > 0:
            self.sock.settimeout(left)
            try:
                msgs.append(self.sock.recv(4096).decode())
            except TimeoutError:
                break
            if until is not None and until(msgs):
                break
        return msgs

    def close(self) -> None:
        self.sock.close()
        os.unlink(self.path)


def pings(msgs: list[str]) -> int:
    return sum("WATCHDOG=1" in m.split("\n") for m in msgs)


def test_watchdog_pings_stop_while_the_tick_loop_stalls(tmp_path):
    stall = tmp_path / "stall"
    notify = NotifySocket(str(tmp_path / "notify.sock"))
    env = {"NOTIFY_SOCKET": notify.path, "WATCHDOG_USEC": "200000",   # a ping due every 0.1 s
           "FACED_DEBUG_STALL_FILE": str(stall)}
    try:
        with DaemonProcess(env=env, disable=("idle",)) as d, d.subscriber(("frame",)) as sub:
            msgs = notify.collect(10.0, until=lambda m: pings(m) >= 5)
            assert pings(msgs) >= 5, msgs
            stall.touch()                                   # the tick thread blocks
            while sub.next_frame(timeout=1.0) is not None:  # until frames stop coming
                pass
            notify.collect(0.3)                             # a ping in flight at the stall
            stalled = notify.collect(1.5)
            assert pings(stalled) == 0, stalled
            assert d.ctl("help")["ok"]                      # the rest of the daemon answers
            assert d.proc.poll() is None
            stall.unlink()                                  # the loop goes on
            msgs = notify.collect(10.0, until=lambda m: pings(m) >= 3)
            assert pings(msgs) >= 3, msgs
            assert sub.next_frame(timeout=5.0) is not None
            st = d.ctl("status")["status"]
            assert st["tick"]["missed"] > 0, st["tick"]     # the stall is counted, not burst out
            assert d.stop() == 0
    finally:
        notify.close()
