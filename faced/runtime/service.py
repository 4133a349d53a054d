"""Service integration: sd_notify (READY, STATUS, WATCHDOG, RELOADING, STOPPING) and
journald-friendly logging.

The notify client is ours (a few lines of the documented protocol): datagrams of
``KEY=VALUE`` lines to the AF_UNIX socket named by ``$NOTIFY_SOCKET`` (a path, or an
abstract name starting with ``@``).  Without ``$NOTIFY_SOCKET`` every call does nothing.
"""

from __future__ import annotations

import logging
import os
import socket
import sys
import time
from collections.abc import Mapping


class Notifier:
    def __init__(self, env: Mapping[str, str] | None = None) -> None:
        env = os.environ if env is None else env
        self.address = env.get("NOTIFY_SOCKET")
        usec = env.get("WATCHDOG_USEC")
        pid = env.get("WATCHDOG_PID")
        self.watchdog_s: float | None = None
        if usec and usec.isdigit() and (not pid or pid == str(os.getpid())):
            self.watchdog_s = int(usec) / 1e6
        self._sock: socket.socket | None = None
        self._last_watchdog = 0.0
        if self.address:
            addr = self.address
            if addr.startswith("@"):
                addr = "\0" + addr[1:]
            self._addr = addr
            self._sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
            self._sock.setblocking(False)

    @property
    def enabled(self) -> bool:
        return self._sock is not None

    def notify(self, **fields: str | int) -> bool:
        if self._sock is None:
            return False
        msg = "\n".join(f"{k.upper()}={v}" for k, v in fields.items()).encode()
        try:
            self._sock.sendto(msg, self._addr)
            return True
        except OSError:
            return False

    def ready(self, status: str = "") -> None:
        self.notify(ready=1, status=status or "publishing", mainpid=os.getpid())

    def status(self, text: str) -> None:
        self.notify(status=text)

    def reloading(self) -> None:
        self.notify(reloading=1, monotonic_usec=int(time.monotonic() * 1e6))

    def stopping(self) -> None:
        self.notify(stopping=1)

    def watchdog_due(self, now: float) -> None:
        """Ping the watchdog at half its interval; called from the tick loop, so a stuck
        loop stops the pings and systemd restarts the service."""
        if self.watchdog_s and now - self._last_watchdog >= self.watchdog_s / 2:
            self._last_watchdog = now
            self.notify(watchdog=1)

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close()


_PRIORITY = {logging.DEBUG: 7, logging.INFO: 6, logging.WARNING: 4, logging.ERROR: 3, logging.CRITICAL: 2}


class JournalFormatter(logging.Formatter):
    """``<N>logger: message``: the syslog priority prefix journald reads from stderr."""

    def format(self, record: logging.LogRecord) -> str:
        text = super().format(record)
        prio = _PRIORITY.get(record.levelno, 6)
        return "\n".join(f"<{prio}>{record.name}: {line}" for line in text.splitlines())


def setup_logging(level: str = "info", fmt: str = "journal") -> None:
    handler = logging.StreamHandler(sys.stderr)
    if fmt == "journal":
        handler.setFormatter(JournalFormatter("%(message)s"))
    else:
        handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
    root = logging.getLogger("faced")
    root.handlers[:] = [handler]
    root.setLevel(level.upper())
    root.propagate = False


__all__ = ["Notifier", "JournalFormatter", "setup_logging"]
