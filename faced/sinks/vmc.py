"""The ``vmc`` sink: OSC over UDP speaking the VMC protocol as a Performer.

Consumes fused frames; emits per frame one bundle with ``/VMC/Ext/OK``, exactly one
``/VMC/Ext/T``, every ``/VMC/Ext/Blend/Val`` in the character profile's spelling,
``/VMC/Ext/Blend/Apply`` and ``/VMC/Ext/Bone/Pos`` for ``Head`` (and ``LeftEye`` /
``RightEye`` when gaze is known), all values float32, to every target.  Receivers
(EVMC4U, GodotXRVmcTracker, VSeeFace...) listen on 39539 by default.  Non-blocking UDP:
a send that would block is dropped and counted.
"""

from __future__ import annotations

import socket
from dataclasses import dataclass


from faced import channels, profiles
from faced.core.frame import FusedFrame
from faced.errors import ConfigError, DeviceError
from faced.schema import opt
from faced.sinks.base import Sink
from faced.wire.osc import VmcEncoder

_NA = channels.N_ARKIT
_G = channels.GAZE_SLICE.start


@dataclass(frozen=True)
class VmcOptions:
    targets: list[str] = opt(["127.0.0.1:39539"], "host:port receivers (VMC Marionettes)")
    profile: str = opt("arkit", "character profile: arkit, vrm, fuse, a name in configs/characters or a TOML path")
    head_position: tuple[float, float, float] = opt((0.0, 0.0, 0.0), "Head bone local position sent with its rotation (Unity metres)")
    eyes: bool = opt(True, "send LeftEye/RightEye bones when gaze is known")

    def __post_init__(self) -> None:
        for i, t in enumerate(self.targets):
            parse_target(t, f"targets[{i}]")
        profiles.load(self.profile, "profile")


def parse_target(t: str, path: str) -> tuple[str, int]:
    host, sep, port = t.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ConfigError(path, t, "host:port with a port in 1..65535")
    return host.strip("[]"), int(port)


class VmcSink(Sink):
    kind = "vmc"
    Options = VmcOptions

    def _open(self) -> None:
        o: VmcOptions = self.options
        self.profile = profiles.load(o.profile)
        self._enc = VmcEncoder(self.profile.outputs, eyes=False)
        self._enc_eyes = VmcEncoder(self.profile.outputs, eyes=True)
        self._targets = []
        for i, t in enumerate(o.targets):
            host, port = parse_target(t, f"sinks.{self.name}.targets[{i}]")
            try:
                info = socket.getaddrinfo(host, port, type=socket.SOCK_DGRAM)[0]
            except socket.gaierror as err:
                raise DeviceError(f"sinks.{self.name}.targets[{i}]: cannot resolve {t!r}: {err}") from err
            self._targets.append(info)
        self._socks: dict[int, socket.socket] = {}
        for fam, *_ in self._targets:
            if fam not in self._socks:
                s = socket.socket(fam, socket.SOCK_DGRAM)
                s.setblocking(False)
                self._socks[fam] = s
        self._t0: float | None = None  # /VMC/Ext/T counts seconds from the first frame (float32-safe)
        self._head_pos = tuple(float(c) for c in o.head_position)

    def _close(self) -> None:
        for s in self._socks.values():
            s.close()

    def encode(self, frame: FusedFrame) -> bytes:
        if self._t0 is None:
            self._t0 = frame.mono
        t = frame.mono - self._t0
        v = frame.values
        weights = self.profile.apply(v[:_NA])
        px, py, pz = self._head_pos
        to_unity, quat = channels.gltf_to_unity_quat, channels.euler_to_quat
        bones = [px, py, pz, *to_unity(quat(v.item(_NA), v.item(_NA + 1), v.item(_NA + 2)))]
        if self.options.eyes and frame.gaze_known:
            for yaw_i, pitch_i in ((_G, _G + 1), (_G + 2, _G + 3)):
                bones += [0.0, 0.0, 0.0, *to_unity(quat(v.item(yaw_i), v.item(pitch_i), 0.0))]
            return self._enc_eyes.encode(t, weights, bones)
        return self._enc.encode(t, weights, bones)

    def _send(self, frame: FusedFrame) -> bool:
        data = self.encode(frame)
        ok = True
        for fam, _type, _proto, _canon, addr in self._targets:
            try:
                self._socks[fam].sendto(data, addr)
            except (BlockingIOError, InterruptedError):
                ok = False
            except ConnectionRefusedError:
                # ICMP port unreachable from an earlier datagram: nobody listens yet; normal for UDP
                self.count("refused")
        return ok


SINK = VmcSink
