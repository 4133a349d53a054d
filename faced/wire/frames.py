"""msgpack codec of faced's ZeroMQ messages (see protocol/README.md).

Pure code (msgpack, numpy).  A message is the multipart ``[topic, msgpack map]``.
Topic ``frame``::

    {"v": 1, "seq": int, "t": float,            # Unix seconds at publish
     "weights": {ARKit name: float},            # all 52, in [0, 1]
     "head": {"yaw": f, "pitch": f, "roll": f,  # degrees, faced's convention
              "quat": [x, y, z, w]},            # glTF frame
     "gaze": {"left": {"yaw": f, "pitch": f}, "right": {...}},   # only when known
     "sources": {"regions": {region: name | None}, "alpha": {name: float}},
     "capture_mono": float, "delay_ms": float,  # when the frame carries a fresh capture
     "extra": {source name: map}}               # optional per-source details

Topic ``status``: ``{"v": 1, "t": float, ...}`` (see the spec).
"""

from __future__ import annotations

import struct
import threading
from typing import Any

import msgpack

from faced import channels
from faced._version import PROTOCOL_VERSION
from faced.core.frame import FusedFrame
from faced.errors import ProtocolError

TOPIC_FRAME = b"frame"
TOPIC_STATUS = b"status"

_ARKIT = channels.ARKIT_NAMES
_N_ARKIT = channels.N_ARKIT
_H = channels.N_ARKIT
_G = channels.N_ARKIT + 3


def frame_map(frame: FusedFrame, include_extra: bool = True) -> dict[str, Any]:
    """The protocol map of a fused frame."""
    v = frame.values.tolist()
    yaw, pitch, roll = v[_H], v[_H + 1], v[_H + 2]
    out: dict[str, Any] = {
        "v": PROTOCOL_VERSION,
        "seq": frame.seq,
        "t": frame.t,
        "weights": dict(zip(_ARKIT, v[:_N_ARKIT])),
        "head": {"yaw": yaw, "pitch": pitch, "roll": roll,
                 "quat": list(channels.euler_to_quat(yaw, pitch, roll))},
        "sources": {"regions": frame.drivers, "alpha": frame.alphas},
    }
    if frame.gaze_known:
        out["gaze"] = {"left": {"yaw": v[_G], "pitch": v[_G + 1]},
                       "right": {"yaw": v[_G + 2], "pitch": v[_G + 3]}}
    if frame.capture_mono is not None:
        out["capture_mono"] = frame.capture_mono
        out["delay_ms"] = (frame.mono - frame.capture_mono) * 1000.0
    if include_extra and frame.extra:
        out["extra"] = frame.extra
    return out


def _default(obj: Any) -> Any:
    # numpy scalars and arrays in extras
    if hasattr(obj, "tolist"):
        return obj.tolist()
    raise TypeError(f"cannot encode {type(obj).__name__} in a faced message")


def pack(obj: dict[str, Any]) -> bytes:
    out: bytes = msgpack.packb(obj, use_bin_type=True, default=_default)
    return out


def _packed(obj: Any) -> bytes:
    out: bytes = msgpack.packb(obj, use_bin_type=True)
    return out


class _FrameLayout:
    """The bytes msgpack makes of the ``weights`` and ``head`` maps of :func:`frame_map`,
    prepared once as one ``struct`` format: the keys and map headers are fixed strings,
    the 52 weights, yaw, pitch, roll and the quaternion are its 59 float64 slots.  What
    varies in size (seq, t, the source maps, extras) is packed by msgpack around it, so
    the body is byte for byte ``pack(frame_map(frame))`` (tests/wire/test_frames_fast.py
    checks it on random frames)."""

    def __init__(self) -> None:
        fixed: list[bytes] = []
        fmt = ">"
        pending = _packed("weights") + b"\xde" + struct.pack(">H", _N_ARKIT)
        keys = [_packed(name) for name in _ARKIT] + [
            _packed("head") + b"\x84" + _packed("yaw"), _packed("pitch"), _packed("roll"), _packed("quat") + b"\x94",
            b"", b"", b""]
        for key in keys:
            pending += key + b"\xcb"
            fixed.append(pending)
            fmt += f"{len(pending)}sd"
            pending = b""
        self.struct = struct.Struct(fmt)
        #: the struct's arguments: fixed strings at even places, the floats go between
        self.args: list[Any] = [None] * (2 * len(fixed))
        self.args[0::2] = fixed
        self.n_floats = len(fixed)


_LAYOUT = _FrameLayout()
_MAP_HEADERS = [bytes((0x80 | n,)) for n in range(16)]
#: the maps of drivers and strengths last packed and the msgpack bytes of their
#: ``"sources"`` key and value (one tuple, replaced whole: safe across threads)
_SOURCES: list[tuple[Any, Any, bytes]] = [(None, None, b"")]
_local = threading.local()
_MEMO: list[tuple[Any, Any, list[float], tuple[float, float, float, float]]] = [(None, None, [], (0, 0, 0, 1.0))]


def frame_floats(frame: FusedFrame) -> tuple[list[float], tuple[float, float, float, float]]:
    """The frame's channel values as Python floats and its head quaternion (glTF frame),
    made once per frame for every encoder that asks (msgpack, VMC): kept for the newest
    frame and its values array (a published frame's arrays are not changed in place)."""
    memo = _MEMO[0]
    v = frame.values
    if memo[0] is frame and memo[1] is v:
        return memo[2], memo[3]
    floats = v.tolist()
    q = channels.euler_to_quat(floats[_H], floats[_H + 1], floats[_H + 2])
    _MEMO[0] = (frame, v, floats, q)
    return floats, q


def _packer() -> msgpack.Packer:
    """This thread's msgpack packer (a packer is not thread-safe; making one per call
    costs more than packing a frame)."""
    p = getattr(_local, "packer", None)
    if p is None:
        p = _local.packer = msgpack.Packer(use_bin_type=True, default=_default, autoreset=True)
    return p


def _fast_body(frame: FusedFrame, include_extra: bool) -> bytes | None:
    """``pack(frame_map(frame))`` from the prepared layout; None when the values are not
    floats (msgpack would pack them otherwise), so the caller packs the map."""
    v = frame.values
    if v.dtype.kind != "f" or v.shape != (channels.N_CHANNELS,):
        return None
    lay, p = _LAYOUT, _packer()
    vals, quat = frame_floats(frame)
    args = list(lay.args)
    args[1:2 * _G:2] = vals[:_G]
    args[2 * _G + 1::2] = quat
    head = [("v", PROTOCOL_VERSION), ("seq", frame.seq), ("t", frame.t)]
    # the "sources" entry: packed again only for other maps than the last frame's (fusion
    # hands out the same map objects while the drivers and strengths stay the same, and
    # a frame's maps are not changed once made)
    drivers, alphas = frame.drivers, frame.alphas
    memo = _SOURCES[0]
    if memo[0] is not drivers or memo[1] is not alphas:
        memo = _SOURCES[0] = (drivers, alphas,
                              p.pack_map_pairs([("sources", {"regions": drivers, "alpha": alphas})])[1:])
    tail: list[tuple[str, Any]] = []
    if frame.gaze_known:
        tail.append(("gaze", {"left": {"yaw": vals[_G], "pitch": vals[_G + 1]},
                              "right": {"yaw": vals[_G + 2], "pitch": vals[_G + 3]}}))
    cap = frame.capture_mono
    if cap is not None:
        tail += (("capture_mono", cap), ("delay_ms", (frame.mono - cap) * 1000.0))
    if include_extra and frame.extra:
        tail.append(("extra", frame.extra))
    # both lists are fixmaps (one header byte); the body's own header counts every key
    parts = [_MAP_HEADERS[len(head) + 3 + len(tail)], p.pack_map_pairs(head)[1:], lay.struct.pack(*args),
             memo[2]]
    if tail:
        parts.append(p.pack_map_pairs(tail)[1:])
    return b"".join(parts)


def encode_frame(frame: FusedFrame, include_extra: bool = True) -> list[bytes]:
    """The multipart message ``[b"frame", msgpack map]`` (the bytes of
    ``pack(frame_map(frame))``, built from a prepared layout)."""
    body = _fast_body(frame, include_extra)
    return [TOPIC_FRAME, body if body is not None else pack(frame_map(frame, include_extra))]


def encode_status(status: dict[str, Any]) -> list[bytes]:
    return [TOPIC_STATUS, pack({"v": PROTOCOL_VERSION, **status})]


def decode(parts: list[bytes]) -> tuple[str, dict[str, Any]]:
    """Decode a multipart message into (topic, map); ProtocolError if it is not one."""
    if len(parts) < 2:
        raise ProtocolError(f"expected a multipart message [topic, msgpack map], got {len(parts)} part(s)")
    topic = parts[0].decode("utf-8", "replace")
    try:
        body = msgpack.unpackb(parts[1], raw=False, strict_map_key=False)
    except (msgpack.exceptions.ExtraData, msgpack.exceptions.UnpackException, ValueError) as err:
        raise ProtocolError(f"topic {topic!r}: body is not msgpack: {err}") from err
    if not isinstance(body, dict):
        raise ProtocolError(f"topic {topic!r}: body must be a map, got {type(body).__name__}")
    v = body.get("v")
    if not isinstance(v, int):
        raise ProtocolError(f"topic {topic!r}: missing integer 'v' (protocol version)")
    if v > PROTOCOL_VERSION:
        raise ProtocolError(f"topic {topic!r}: protocol version {v} is newer than this client's "
                            f"{PROTOCOL_VERSION}; upgrade faced")
    return topic, body


__all__ = ["TOPIC_FRAME", "TOPIC_STATUS", "frame_floats", "frame_map", "pack", "encode_frame", "encode_status",
           "decode"]
