"""The ``vmc`` sink: OSC over UDP speaking the VMC protocol as a Performer.

Consumes fused frames; emits per frame one bundle (made by :class:`faced.wire.vmc.VmcMapper`)
with ``/VMC/Ext/OK``, exactly one ``/VMC/Ext/T``, every ``/VMC/Ext/Blend/Val`` in the
character profile's spelling, ``/VMC/Ext/Blend/Apply`` and ``/VMC/Ext/Bone/Pos`` for
``Head``, ``LeftEye`` and ``RightEye`` (every bundle while ``eyes``; at rest while gaze is
unknown), each at its rest local position (the user's ``avatar`` or a template humanoid),
plus, for receivers that need a whole body, every humanoid bone at rest.  All values
float32, to every target.  Receivers (EVMC4U, GodotXRVmcTracker, VSeeFace...) listen on
39539 by default; ``preset`` picks the spelling and bones each expects
(docs/engines.md).  Non-blocking UDP: a send that would block is dropped and counted.
"""

from __future__ import annotations

import logging
import socket
from dataclasses import dataclass
from typing import Any

from faced import profiles
from faced.core.frame import FusedFrame
from faced.errors import ConfigError, DeviceError
from faced.schema import opt
from faced.sinks.base import Sink, parse_target
from faced.wire.vmc import DEFAULT_REST, BoneRest, RestPose, VmcMapper

__all__ = ["VmcOptions", "VmcSink", "PRESETS", "parse_target", "SINK"]

log = logging.getLogger("faced.sink.vmc")

#: preset -> (profile, send the whole body at rest).  "" is faced's plain default.
PRESETS: dict[str, tuple[str, bool]] = {
    "": ("arkit", False),
    "evmc4u": ("vrm", False),          # EVMC4U with a VRM 0.x model: BlendShapePreset names
    "vseeface": ("arkit-pascal", False),   # VSeeFace perfect sync: clips named like ARKit's shapes
    "godot": ("arkit-pascal", True),   # GodotXRVmcTracker: exact PascalCase, a body at rest
    "vrm": ("vrm1", False),            # a VRM 1.0 model: expression presets aa ih ou ee oh ...
}


@dataclass(frozen=True)
class VmcOptions:
    targets: list[str] = opt(["127.0.0.1:39539"], "host:port receivers (VMC Marionettes; a broadcast "
                             "address, e.g. 192.168.1.255:39539, reaches every one on that network)")
    preset: str = opt("", "receiver preset: evmc4u, vseeface, godot, vrm (empty: ARKit names, face bones)",
                      choices=tuple(PRESETS))
    profile: str = opt("", "character profile: arkit, vrm, vrm1, fuse, a name in faced/data/characters "
                       "(arkit-pascal) or a TOML path; empty: the preset's")
    avatar: str = opt("", "the receiver's avatar (.vrm, .glb, .gltf): bone rest positions are read from it; "
                      "empty: a template humanoid")
    head_position: tuple[float, float, float] | None = opt(
        None, "Head bone local position (Unity metres); unset: from the avatar or the template")
    eyes: bool = opt(True, "send LeftEye/RightEye in every bundle (at rest while gaze is unknown)")
    eye_ease_ms: float = opt(150.0, "time constant of the eyes' ease back to rest when gaze is lost",
                             min=0.0, max=10000.0)
    body: bool | None = opt(None, "send every humanoid bone at rest (unset: the preset decides)")

    def __post_init__(self) -> None:
        for i, t in enumerate(self.targets):
            parse_target(t, f"targets[{i}]")
        profiles.load(self.resolved_profile, "profile")
        if self.avatar and not self.avatar.lower().endswith((".vrm", ".glb", ".gltf")):
            raise ConfigError("avatar", self.avatar, "a .vrm, .glb or .gltf file")

    @property
    def resolved_profile(self) -> str:
        return self.profile or PRESETS[self.preset][0]

    @property
    def resolved_body(self) -> bool:
        return PRESETS[self.preset][1] if self.body is None else self.body


class VmcSink(Sink):
    kind = "vmc"
    Options = VmcOptions

    def rest_pose(self) -> RestPose:
        """The avatar's rest pose, or the template's when there is no usable avatar (the
        error is logged, counted as ``avatar_errors`` and shown as ``last_error``)."""
        o: VmcOptions = self.options
        rest = DEFAULT_REST
        if o.avatar:
            from faced.character.avatar import AvatarError, load_avatar

            try:
                rest = load_avatar(o.avatar)
            except AvatarError as err:
                self.count("avatar_errors")
                self._last_error = f"{err}; using the template humanoid"
                log.warning("sink %s (vmc): %s", self.name, self._last_error)
        if o.head_position is not None:
            head = rest.bones.get("Head", DEFAULT_REST.bones["Head"])
            pos = (float(o.head_position[0]), float(o.head_position[1]), float(o.head_position[2]))
            rest = RestPose({**rest.bones, "Head": BoneRest(pos, head.rotation)}, rest.source)
        return rest

    def make_mapper(self, t0: float | None = None) -> VmcMapper:
        o: VmcOptions = self.options
        self.profile = profiles.load(o.resolved_profile)
        self.rest = self.rest_pose()
        return VmcMapper(self.profile.outputs, self.profile.apply, self.rest, eyes=o.eyes,
                         body=o.resolved_body, ease_s=o.eye_ease_ms / 1000.0, t0=t0)

    def _open(self) -> None:
        o: VmcOptions = self.options
        self._mapper = self.make_mapper()
        targets = []
        for i, t in enumerate(o.targets):
            host, port = parse_target(t, f"sinks.{self.name}.targets[{i}]")
            try:
                targets.append(socket.getaddrinfo(host, port, type=socket.SOCK_DGRAM)[0])
            except socket.gaierror as err:
                raise DeviceError(f"sinks.{self.name}.targets[{i}]: cannot resolve {t!r}: {err}") from err
        # one socket per target, connected once: a send then skips the address parsing and
        # the kernel's route lookup of sendto
        self._socks: list[socket.socket] = []
        try:
            for fam, _type, _proto, _canon, addr in targets:
                s = socket.socket(fam, socket.SOCK_DGRAM)
                self._socks.append(s)
                s.setblocking(False)
                if fam == socket.AF_INET:       # a broadcast target (192.168.1.255: every receiver on the LAN)
                    s.setsockopt(socket.SOL_SOCKET, socket.SO_BROADCAST, 1)
                s.connect(addr)
        except OSError as err:
            self._close()
            raise DeviceError(f"sinks.{self.name}.targets: cannot open a UDP socket to {addr!r}: {err}") from err

    def _close(self) -> None:
        for s in self._socks:
            s.close()

    def encode(self, frame: FusedFrame) -> bytes:
        return self._mapper.encode(frame)

    def _health(self) -> dict[str, Any]:
        rest = getattr(self, "rest", None)
        return {"rest_pose": rest.source} if rest is not None else {}

    def _send(self, frame: FusedFrame) -> bool:
        data = self.encode(frame)
        ok = True
        for s in self._socks:
            try:
                s.send(data)
            except (BlockingIOError, InterruptedError):
                ok = False
            except ConnectionRefusedError:
                # ICMP port unreachable from an earlier datagram: a connected UDP socket
                # reports it on the next send, which is then not sent.  Nobody listened
                # (normal for UDP): counted, and this frame sent again now that the error
                # is cleared, so a receiver that has just started loses nothing
                self.count("refused")
                try:
                    s.send(data)
                except OSError:
                    ok = False
        return ok


SINK = VmcSink
