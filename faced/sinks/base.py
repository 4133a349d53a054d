"""The sink interface: every output (ZeroMQ, OSC/VMC, Live Link...) is an adapter
behind these few methods.

A sink consumes :class:`FusedFrame` objects from the tick loop and emits bytes on a
socket.  ``send`` runs on the tick loop and must never block: use non-blocking sockets
and count what is dropped.  ``send_status`` gets the status map about once a second.
Subclasses set ``kind`` and ``Options`` and override ``_open``, ``_close``, ``_send``
and optionally ``_send_status``.
"""

from __future__ import annotations

import logging
import threading
from typing import Any, ClassVar

from faced.core.frame import FusedFrame
from faced.errors import ConfigError
from faced.schema import NoOptions

__all__ = ["Sink", "parse_target"]

log = logging.getLogger("faced.sink")


def parse_target(text: str, path: str = "targets") -> tuple[str, int]:
    """``"host:port"`` or ``"[v6addr]:port"`` -> (host, port); ConfigError when malformed."""
    allowed = 'host:port with a port in 1..65535 (IPv6 as "[::1]:PORT")'
    if not isinstance(text, str):
        raise ConfigError(path, text, allowed)
    if text.startswith("["):
        host, sep, rest = text[1:].partition("]")
        if not sep or not rest.startswith(":"):
            raise ConfigError(path, text, allowed)
        port_text = rest[1:]
    else:
        host, sep, port_text = text.rpartition(":")
        if not sep or ":" in host:
            raise ConfigError(path, text, allowed)
    if not host or not port_text.isdigit() or not 1 <= int(port_text) <= 65535:
        raise ConfigError(path, text, allowed)
    return host, int(port_text)


class Sink:
    kind: ClassVar[str] = "?"
    Options: ClassVar[type] = NoOptions

    def __init__(self, name: str, options: Any = None) -> None:
        self.name = name
        self.options = options if options is not None else self.Options()
        self._counters: dict[str, int] = {"frames": 0, "dropped": 0, "errors": 0}
        self._lock = threading.Lock()
        self._open_ = False
        self._last_error = ""
        self._prepared: tuple[dict[str, Any], Any] | None = None

    def open(self) -> None:
        """Bind or connect.  Raises DeviceError/FacedError with a clear message on failure
        (for example a port already in use)."""
        if not self._open_:
            self._open()
            self._open_ = True

    def close(self) -> None:
        if self._open_:
            self._open_ = False
            self._close()

    def send(self, frame: FusedFrame) -> None:
        """Publish one frame; never blocks, never raises (errors are counted)."""
        if not self._open_:
            return
        try:
            sent = self._send(frame)
        except Exception as err:  # noqa: BLE001 - a sink error never stops the loop
            self.count("errors")
            msg = f"{type(err).__name__}: {err}"
            if msg != self._last_error:
                self._last_error = msg
                log.warning("sink %s (%s): %s", self.name, self.kind, msg)
            return
        # only the publishing thread (under the engine's lock) writes these two counters,
        # and health() copies the map under the lock: no lock per frame
        self._counters["frames" if sent is not False else "dropped"] += 1

    def prepare_status(self, status: dict[str, Any]) -> None:
        """Encode ``status`` now, off the tick thread (the engine calls it where it builds
        the map); the next ``send_status(status)`` of that same map only sends."""
        try:
            self._prepared = (status, self._prepare_status(status))
        except Exception as err:  # noqa: BLE001 - send_status encodes it again and counts the error
            self._prepared = None
            log.warning("sink %s status: %s: %s", self.name, type(err).__name__, err)

    def send_status(self, status: dict[str, Any]) -> None:
        if not self._open_:
            return
        prepared = self._prepared
        try:
            self._send_status(status, prepared[1] if prepared is not None and prepared[0] is status else None)
        except Exception as err:  # noqa: BLE001
            self.count("errors")
            log.warning("sink %s status: %s: %s", self.name, type(err).__name__, err)

    def health(self) -> dict[str, Any]:
        with self._lock:
            out = {"kind": self.kind, "open": self._open_, "counters": dict(self._counters)}
        if self._last_error:
            out["last_error"] = self._last_error
        out.update(self._health())
        return out

    def note_error(self, message: str) -> None:
        """Remember the newest error for status (``last_error``)."""
        self._last_error = message

    def count(self, counter: str, n: int = 1) -> None:
        with self._lock:
            self._counters[counter] = self._counters.get(counter, 0) + n

    # hooks
    def _open(self) -> None: ...
    def _close(self) -> None: ...
    def _send(self, frame: FusedFrame) -> bool | None:
        """Send; return False if the frame was dropped (full queue, would block)."""
        raise NotImplementedError

    def _prepare_status(self, status: dict[str, Any]) -> Any:
        """What ``_send_status`` gets as ``prepared`` (the encoded map); None: nothing."""
        return None

    def _send_status(self, status: dict[str, Any], prepared: Any = None) -> None: ...
    def _health(self) -> dict[str, Any]:
        return {}
