"""The ``livelink`` sink: faced frames as Unreal Live Link Face UDP packets.

Consumes :class:`FusedFrame` objects from the tick loop and emits one datagram per frame
(layout: protocol/livelink.md, encoder: :mod:`faced.wire.livelink`) to every target.  It
never blocks: the sockets are non-blocking; a full socket buffer counts ``dropped``, a
failed send (unreachable host, no route) counts ``errors`` and is logged once per
distinct message.
"""

from __future__ import annotations

import logging
import os
import socket
import time
import uuid
from dataclasses import dataclass
from typing import Any, Literal

from faced import resources
from faced.core.frame import FusedFrame
from faced.errors import ConfigError, DeviceError
from faced.schema import opt
from faced.sinks.base import Sink, parse_target
from faced.wire import livelink

__all__ = ["LiveLinkOptions", "LiveLinkSink", "installation_device_id", "parse_target", "seconds_of_day", "SINK"]

log = logging.getLogger("faced.sink.livelink")


@dataclass(frozen=True)
class LiveLinkOptions:
    targets: list[str] = opt([f"127.0.0.1:{livelink.DEFAULT_PORT}"],
                             "where to send packets: a list of host:port (Unreal listens on 11111)")
    subject_name: str = opt("faced", "the Live Link subject name Unreal shows")
    device_id: str = opt("", "the device id in every packet; empty: a UUID kept for this installation "
                         "and sink (Unreal keeps one subject per device id)")
    fps: int = opt(60, "frame rate numerator written in the frame time", min=1, max=240000)
    fps_denominator: int = opt(1, "frame rate denominator written in the frame time", min=1, max=1001)
    angle_unit: Literal["radians", "degrees", "normalized"] = opt(
        "radians", "unit of the head and eye rotation curves", choices=("radians", "degrees", "normalized"))

    def __post_init__(self) -> None:
        if not self.targets:
            raise ConfigError("targets", self.targets, "at least one host:port")
        for i, t in enumerate(self.targets):
            parse_target(t, f"targets[{i}]")
        for field in ("subject_name", "device_id"):
            value = getattr(self, field)
            size = len(value.encode("utf-8"))
            if not (0 if field == "device_id" else 1) <= size <= livelink.MAX_STRING_BYTES:
                raise ConfigError(field, value, f"a string of 1..{livelink.MAX_STRING_BYTES} UTF-8 bytes")
        names = len(self.subject_name.encode("utf-8")) + (len(self.device_id.encode("utf-8")) or UUID_CHARS)
        if names > livelink.MAX_NAMES_BYTES:
            field = "subject_name" if len(self.subject_name.encode("utf-8")) >= len(self.device_id.encode("utf-8")) \
                else "device_id"
            raise ConfigError(field, getattr(self, field), (
                f"device id and subject name together at most {livelink.MAX_NAMES_BYTES} UTF-8 bytes "
                f"(they have {names}): Unreal reads a packet into a {livelink.UNREAL_MAX_PACKET}-byte buffer "
                "and silently drops longer ones"))


UUID_CHARS = 36
_ID_FILE = "livelink-device-id"


def installation_device_id(sink_name: str) -> str:
    """A 36-character UUID for this installation and sink, as the Live Link Face app sends
    one per phone: ``uuid5(installation UUID, sink name)``.  The installation UUID is made
    once and kept in the state folder (:func:`faced.resources.state_dir`); when that folder
    is not writable the id is derived from the host and user (still stable, logged)."""
    path = resources.state_dir() / _ID_FILE
    try:
        base = uuid.UUID(path.read_text(encoding="ascii").strip())
    except (OSError, ValueError):
        base = uuid.uuid4()
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_name(f".{_ID_FILE}.{os.getpid()}")
            tmp.write_text(str(base) + "\n", encoding="ascii")
            os.replace(tmp, path)
        except OSError as err:
            base = uuid.uuid5(uuid.NAMESPACE_DNS, f"{socket.gethostname()}.{os.getuid()}.faced")
            log.warning("livelink: cannot keep the installation id in %s (%s); using %s from the host name",
                        path, err.strerror, base)
    return str(uuid.uuid5(base, sink_name)).upper()


def seconds_of_day(unix_t: float) -> float:
    """Seconds since local midnight for Unix time ``unix_t`` (the timecode clock)."""
    lt = time.localtime(unix_t)
    return lt.tm_hour * 3600 + lt.tm_min * 60 + lt.tm_sec + (unix_t % 1.0)


class LiveLinkSink(Sink):
    """Sends Live Link Face packets to each target; see the module docstring."""

    kind = "livelink"
    Options = LiveLinkOptions

    def __init__(self, name: str, options: LiveLinkOptions | None = None) -> None:
        super().__init__(name, options)
        opts: LiveLinkOptions = self.options
        self.device_id = opts.device_id or installation_device_id(name)
        self._encoder = livelink.LiveLinkEncoder(self.device_id, opts.subject_name, opts.angle_unit)
        self._sockets: dict[int, socket.socket] = {}
        self._addresses: list[tuple[socket.socket, Any, str]] = []

    def _open(self) -> None:
        opts: LiveLinkOptions = self.options
        resolved: list[tuple[int, Any, str]] = []
        for i, text in enumerate(opts.targets):
            host, port = parse_target(text, f"targets[{i}]")
            try:
                infos = socket.getaddrinfo(host, port, type=socket.SOCK_DGRAM)
            except socket.gaierror as err:
                raise DeviceError(f"livelink sink {self.name}: cannot resolve target {text!r}: {err}") from err
            resolved.append((int(infos[0][0]), infos[0][4], text))
        try:
            for fam, sockaddr, text in resolved:
                sock = self._sockets.get(fam)
                if sock is None:
                    sock = socket.socket(fam, socket.SOCK_DGRAM)
                    sock.setblocking(False)
                    self._sockets[fam] = sock
                self._addresses.append((sock, sockaddr, text))
        except OSError as err:
            self._close()
            raise DeviceError(f"livelink sink {self.name}: cannot open a UDP socket: {err}") from err

    def _close(self) -> None:
        for sock in self._sockets.values():
            sock.close()
        self._sockets.clear()
        self._addresses.clear()

    def _send(self, frame: FusedFrame) -> bool:
        opts: LiveLinkOptions = self.options
        ft = livelink.frame_time(seconds_of_day(frame.t), opts.fps, opts.fps_denominator)
        packet = self._encoder.encode(frame.values, ft, frame.gaze_known)
        delivered, failed = True, ""
        for sock, sockaddr, text in self._addresses:
            try:
                sock.sendto(packet, sockaddr)
                self.count("packets")
            except BlockingIOError:
                delivered = False
            except OSError as err:
                failed = f"send to {text} failed: {err}"
        if failed:  # Sink.send counts it once as an error (not as a delivered frame) and logs it
            raise DeviceError(failed)
        return delivered

    def _health(self) -> dict[str, Any]:
        opts: LiveLinkOptions = self.options
        return {"targets": list(opts.targets), "subject_name": opts.subject_name,
                "device_id": self.device_id, "packet_bytes": self._encoder.size}


SINK = LiveLinkSink
