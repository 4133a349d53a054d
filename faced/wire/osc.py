"""OSC 1.0 codec and the VMC (Virtual Motion Capture) Performer encoder.

Pure code (standard library and numpy).  Encoding is our own because the hot path needs
it: :class:`VmcEncoder` prepares the whole bundle layout once per set of names and
writes only the float32 values per frame.  Decoding of input packets uses python-osc's
parser (a well-kept library) through :func:`decode`, which turns its errors into
:class:`ProtocolError` with what was wrong.

Wire rules (OSC 1.0): strings are NUL-terminated and padded to a multiple of 4 bytes,
int32/float32 big-endian, a bundle is ``#bundle\\0`` + 8-byte timetag + elements each
prefixed by their int32 size.  VMC: protocol.vmc.info; values are float32 only.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from faced.errors import ProtocolError

__all__ = ["IMMEDIATE", "BUNDLE_TAG", "osc_string", "message", "bundle", "OscMessage", "decode", "VmcEncoder"]

IMMEDIATE = 1  # the OSC timetag meaning "now"
BUNDLE_TAG = b"#bundle\x00"


def osc_string(s: str | bytes) -> bytes:
    raw = s.encode("utf-8") if isinstance(s, str) else s
    if b"\x00" in raw:
        raise ProtocolError(f"OSC string may not contain NUL: {raw!r}")
    return raw + b"\x00" * (4 - len(raw) % 4)


def message(address: str, *args: Any) -> bytes:
    """Encode one OSC message; args typed by Python type: str s, int i, float f, bytes b, bool T/F."""
    tags = ","
    body = []
    for a in args:
        if isinstance(a, bool):
            tags += "T" if a else "F"
        elif isinstance(a, int):
            tags += "i"
            body.append(struct.pack(">i", a))
        elif isinstance(a, float):
            tags += "f"
            body.append(struct.pack(">f", a))
        elif isinstance(a, str):
            tags += "s"
            body.append(osc_string(a))
        elif isinstance(a, (bytes, bytearray)):
            tags += "b"
            blob = bytes(a)
            body.append(struct.pack(">i", len(blob)) + blob + b"\x00" * (-len(blob) % 4))
        else:
            raise ProtocolError(f"cannot encode OSC argument {a!r} of type {type(a).__name__}")
    return osc_string(address) + osc_string(tags) + b"".join(body)


def bundle(elements: Sequence[bytes], timetag: int = IMMEDIATE) -> bytes:
    out = [BUNDLE_TAG, struct.pack(">Q", timetag)]
    for e in elements:
        out.append(struct.pack(">i", len(e)))
        out.append(e)
    return b"".join(out)


@dataclass(frozen=True)
class OscMessage:
    address: str
    typetags: str
    args: tuple[Any, ...]


def decode(dgram: bytes) -> list[OscMessage]:
    """Decode a datagram (message or bundle, nested bundles flattened) into messages.

    Raises ProtocolError saying what is wrong (not OSC, truncated, bad type tags...).
    """
    from pythonosc.osc_packet import OscPacket, ParseError

    if not dgram:
        raise ProtocolError("empty datagram; expected an OSC message ('/...') or bundle ('#bundle')")
    if dgram[:1] != b"/" and not dgram.startswith(BUNDLE_TAG):
        raise ProtocolError(f"not OSC: datagram starts with {dgram[:8]!r}; expected '/' or '#bundle'")
    _check_structure(dgram, 0)
    try:
        packet = OscPacket(dgram)
    except ParseError as err:
        raise ProtocolError(f"malformed OSC packet ({len(dgram)} bytes): {err}") from err
    except (IndexError, struct.error, UnicodeDecodeError, ValueError) as err:
        raise ProtocolError(f"truncated or malformed OSC packet ({len(dgram)} bytes): {err}") from err
    # python-osc flattens nested bundles into timed messages
    return [OscMessage(t.message.address, _typetags(t.message), tuple(t.message.params))
            for t in packet.messages]


# the type tags python-osc decodes (it logs and misreads c, I and S, so those are refused)
_FIXED = {"i": 4, "f": 4, "r": 4, "m": 4, "d": 8, "h": 8, "t": 8, "T": 0, "F": 0, "N": 0, "[": 0, "]": 0}


def _string_end(dgram: bytes, start: int, what: str) -> int:
    end = dgram.find(b"\x00", start)
    if end < 0:
        raise ProtocolError(f"{what} is not NUL-terminated (truncated packet?)")
    padded = (end + 4) & ~3
    if padded > len(dgram):
        raise ProtocolError(f"{what} padding runs past the end of the packet (truncated?)")
    return padded


def _check_structure(dgram: bytes, depth: int) -> None:
    """Strict OSC 1.0 structure: sizes multiple of 4, every argument inside the packet,
    no trailing bytes, bundle elements within bounds.  (python-osc, which decodes the
    values, is lenient about truncated arguments; faced rejects them.)"""
    if depth > 8:
        raise ProtocolError("bundles nested more than 8 deep")
    n = len(dgram)
    if n % 4:
        raise ProtocolError(f"packet size {n} is not a multiple of 4 (truncated or padded wrongly)")
    if dgram.startswith(BUNDLE_TAG):
        if n < 16:
            raise ProtocolError(f"bundle of {n} bytes has no room for its timetag (needs 16)")
        i = 16
        while i < n:
            if i + 4 > n:
                raise ProtocolError(f"bundle element size at byte {i} is cut off")
            size = struct.unpack(">i", dgram[i:i + 4])[0]
            if size <= 0 or i + 4 + size > n:
                raise ProtocolError(f"bundle element at byte {i} claims {size} bytes, "
                                    f"{n - i - 4} are left")
            _check_structure(dgram[i + 4:i + 4 + size], depth + 1)
            i += 4 + size
        return
    if dgram[:1] != b"/":
        raise ProtocolError(f"bundle element is not an OSC message: starts with {dgram[:8]!r}")
    i = _string_end(dgram, 0, "address")
    if i >= n:
        return  # no type tag string: OSC 1.0 allows it (no arguments)
    if dgram[i:i + 1] != b",":
        raise ProtocolError(f"type tag string must start with ',', got {dgram[i:i + 1]!r}")
    tag_start = i + 1
    i = _string_end(dgram, i, "type tag string")
    tags = dgram[tag_start:dgram.index(b"\x00", tag_start)].decode("ascii", "replace")
    for tag in tags:
        if tag in _FIXED:
            i += _FIXED[tag]
        elif tag == "s":
            i = _string_end(dgram, i, "string argument 's'")
        elif tag == "b":
            if i + 4 > n:
                raise ProtocolError("blob size is cut off (truncated packet?)")
            size = struct.unpack(">i", dgram[i:i + 4])[0]
            if size < 0:
                raise ProtocolError(f"negative blob size {size}")
            i += 4 + ((size + 3) & ~3)
        else:
            raise ProtocolError(f"unknown OSC type tag {tag!r} in ',{tags}' (allowed: i f s b d h t T F N r m [ ])")
        if i > n:
            raise ProtocolError(f"arguments ',{tags}' need more bytes than the packet's {n} (truncated?)")
    if i != n:
        raise ProtocolError(f"{n - i} trailing bytes after the arguments ',{tags}'")


def _typetags(m: Any) -> str:
    dgram = m.dgram
    start = (dgram.index(b"\x00") + 4) & ~3
    if start >= len(dgram):
        return ""  # no type tag string: no arguments
    end = dgram.index(b"\x00", start)
    return str(dgram[start + 1:end].decode("ascii", "replace"))


class VmcEncoder:
    """Encodes one VMC Performer bundle per frame.

    Layout, in this order: ``/VMC/Ext/OK (i 1)``, ``/VMC/Ext/T (f time)``, one
    ``/VMC/Ext/Blend/Val (s name, f value)`` per name, ``/VMC/Ext/Blend/Apply``,
    ``/VMC/Ext/Bone/Pos (s bone, 7 f)`` for each of ``bones`` (default ``Head`` and, with
    ``eyes=True``, ``LeftEye`` and ``RightEye``).  Bone values are Unity's frame
    (px py pz qx qy qz qw).

    The layout is prepared at construction; ``encode`` writes the floats into a copy of
    the template.  Every OSC field is 4-byte aligned, so the template is held as
    big-endian float32 words and the float slots are word indices.
    """

    def __init__(self, names: Sequence[str], eyes: bool = False,
                 bones: Sequence[str] | None = None) -> None:
        self.names = tuple(names)
        if bones is None:
            bones = ["Head"] + (["LeftEye", "RightEye"] if eyes else [])
        self.bones = tuple(bones)
        self.eyes = "LeftEye" in self.bones
        parts: list[bytes] = [BUNDLE_TAG, struct.pack(">Q", IMMEDIATE)]
        offsets: list[int] = []
        pos = len(parts[0]) + len(parts[1])

        def add(msg: bytes, float_offsets: Sequence[int]) -> None:
            nonlocal pos
            parts.append(struct.pack(">i", len(msg)))
            pos += 4
            for off in float_offsets:
                offsets.append(pos + off)
            parts.append(msg)
            pos += len(msg)

        add(message("/VMC/Ext/OK", 1), [])
        t_msg = message("/VMC/Ext/T", 0.0)
        add(t_msg, [len(t_msg) - 4])
        for name in self.names:
            m = message("/VMC/Ext/Blend/Val", name, 0.0)
            add(m, [len(m) - 4])
        add(message("/VMC/Ext/Blend/Apply"), [])
        for bone in self.bones:
            m = message("/VMC/Ext/Bone/Pos", bone, *([0.0] * 7))
            add(m, [len(m) - 28 + 4 * k for k in range(7)])
        raw = b"".join(parts)   # OSC pads every field to 4 bytes: the floats are whole words
        self._template = np.frombuffer(raw, dtype=">f4").copy()
        #: every float slot's word, in order: the time, one per name, 7 per bone
        self.words = np.asarray(offsets, dtype=np.intp) // 4
        n = len(self.names)
        self.n_floats = len(offsets)
        self._n = n
        self.size = len(raw)

    def encode(self, t: float, values: np.ndarray, bones: np.ndarray) -> bytes:
        """``values``: one per name; ``bones``: px py pz qx qy qz qw (Unity frame) per bone,
        as a (n_bones, 7) array or a flat sequence."""
        slots = np.empty(self.n_floats)
        slots[0] = t
        slots[1:1 + self._n] = values
        slots[1 + self._n:] = np.ravel(bones)
        return self.encode_slots(slots)

    def with_slots(self, slots: np.ndarray) -> np.ndarray:
        """A copy of the template (big-endian float32 words) with every float slot written."""
        buf = self._template.copy()
        buf[self.words] = slots
        return buf

    def encode_slots(self, slots: np.ndarray) -> bytes:
        """The bundle from every float slot at once, in :attr:`words` order (the time,
        the values, the bones' 7 floats each): one copy of the template, one store."""
        buf = self._template.copy()
        buf[self.words] = slots
        return buf.tobytes()
