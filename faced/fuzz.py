"""Seeded generators of hostile input for faced's two inputs (the abuse suite and the soak).

Consumes a ``random.Random``; emits raw payloads: control requests (JSON text, msgpack,
random bytes, every command with wrong types, non-finite and huge numbers, deep nesting)
and OSC datagrams (every address faced knows, wrong type tags, truncated messages, nested
and lying bundles).  Same seed, same sequence, so a failure can be replayed::

    rng = random.Random(7)
    for payload in control_requests(rng, 100): ...
"""

from __future__ import annotations

import json
import math
import random
import struct
from collections.abc import Iterator
from typing import Any

import msgpack

__all__ = ["COMMANDS", "OSC_ADDRESSES", "hostile_value", "control_requests", "osc_datagrams",
           "non_finite_requests"]

#: Every control command (engine commands and the default sources' own) with its fields.
COMMANDS: dict[str, tuple[str, ...]] = {
    "help": (), "status": (), "sources": (), "calibrate": (), "reload": ("path",),
    "source.enable": ("name",), "source.disable": ("name",),
    "source.set": ("name", "priority", "weight", "mode", "mask", "fade_ms", "stale_ms", "enabled"),
    "source.command": ("name", "command", "args"),
    "constant.set": ("weights", "replace", "name"), "constant.clear": ("name",),
    "rig.point": ("x", "y"), "rig.switch": ("name",), "rig.neutral": (), "rig.hold": ("expression",),
    "rig.state": (), "rig.rigs": (), "rig.expression.add": ("name", "x", "y", "weights"),
    "rig.expression.move": ("name", "x", "y"), "rig.expression.remove": ("name",),
    "rig.hid_report": ("hex", "profile", "descriptor"),
    "lipsync.viseme": ("args",), "lipsync.visemes": ("args",), "lipsync.weights": ("args",),
    "lipsync.energies": ("args",), "lipsync.shapes": ("args",), "lipsync.release": ("args",),
    "lipsync.params": ("args",), "webcam.calibrate": (), "webcam.state": (), "webcam.reset": (),
}

#: Every OSC address faced routes (VMC data and /faced/ control).
OSC_ADDRESSES = (
    "/VMC/Ext/Blend/Val", "/VMC/Ext/Blend/Apply", "/VMC/Ext/Bone/Pos", "/VMC/Ext/OK", "/VMC/Ext/T",
    "/VMC/Ext/Root/Pos", "/VMC/Ext/Other", "/faced/source/enable", "/faced/source/disable",
    "/faced/calibrate", "/faced/reload", "/faced/rig/point", "/faced/rig/switch", "/faced/rig/hold",
    "/faced/rig/expression.add", "/faced/constant/set", "/faced/constant/clear", "/faced/lipsync/viseme",
    "/faced/lipsync/weights", "/faced/lipsync/energies", "/faced/webcam/calibrate", "/faced/nosuch/cmd",
    "/faced/a/b/c/d", "/faced/", "/", "/unknown",
)

_NAMES = ("idle", "rig", "constant", "external", "webcam", "lipsync", "nosuch", "", "../../etc/passwd")


def hostile_value(rng: random.Random, depth: int = 0, finite: bool = False) -> Any:
    """A value of a random wrong or extreme kind (NaN, inf, 2**63, huge strings, nesting);
    ``finite``: never NaN or an infinity (huge finite numbers still)."""
    pick = rng.randrange(16)
    if pick == 0:
        return 1e300 if finite else math.nan
    if pick == 1:
        return rng.choice((1e38, -1e38) if finite else (math.inf, -math.inf))
    if pick == 2:
        return rng.choice((2**63 - 1, -(2**63), 2**64 - 1, 10**30))
    if pick == 3:
        return rng.choice((1e308, -1e308, 5e-324, -0.0, 1e-300))
    if pick == 4:
        return None
    if pick == 5:
        return rng.choice((True, False))
    if pick == 6:
        return "x" * rng.choice((0, 1, 100, 70_000))
    if pick == 7:
        return rng.choice(_NAMES)
    if pick == 8:
        return rng.uniform(-5, 5)
    if pick == 9:
        return rng.randint(-2000, 2000)
    if pick == 10 and depth < 3:
        return [hostile_value(rng, depth + 1, finite) for _ in range(rng.randrange(4))]
    if pick == 11 and depth < 3:
        return {rng.choice(("jawOpen", "x", "", "mouthSmileLeft", "nope")): hostile_value(rng, depth + 1, finite)
                for _ in range(rng.randrange(4))}
    if pick == 12:
        return [[[[[[[[[[[]]]]]]]]]]]
    if pick == 13:
        return rng.choice(("override", "additive", "all", "mouth", "!head", "nan", "NaN"))
    if pick == 14:
        return {"args": [hostile_value(rng, depth + 1, finite) for _ in range(rng.randrange(4))]} if depth < 3 else 0
    return rng.uniform(-1e6, 1e6)


def _request(rng: random.Random, finite: bool) -> dict[str, Any]:
    cmd = rng.choice(list(COMMANDS))
    req: dict[str, Any] = {"cmd": cmd}
    for f in COMMANDS[cmd]:
        if rng.random() < 0.7:
            req[f] = hostile_value(rng, 0, finite)
    if rng.random() < 0.2:
        req[rng.choice(("args", "extra", "path", "", "cmd2"))] = hostile_value(rng, 0, finite)
    if rng.random() < 0.05:
        req["cmd"] = hostile_value(rng, 0, finite)
    return req


def _json(obj: Any) -> bytes:
    return json.dumps(obj, allow_nan=True).encode()


def _msgpack(obj: Any) -> bytes:
    try:
        out: bytes = msgpack.packb(obj, use_bin_type=True)
    except (OverflowError, TypeError, ValueError):
        out = msgpack.packb({"cmd": "status", "big": str(obj)[:50]})
    return out


def control_requests(rng: random.Random, n: int, finite: bool = False) -> Iterator[bytes]:
    """``n`` control payloads, each one ZeroMQ message; ``finite``: no NaN or infinity
    in them (see :func:`non_finite_requests` for those, one field at a time)."""
    for _ in range(n):
        kind = rng.randrange(10)
        if kind < 5:
            yield _json(_request(rng, finite))
        elif kind < 7:
            yield _msgpack(_request(rng, finite))
        elif kind == 7:
            yield rng.randbytes(rng.randrange(0, 600))
        elif kind == 8:
            text = _json(_request(rng, finite))
            yield text[:rng.randrange(len(text) + 1)]
        else:
            yield rng.choice((b"[" * 100_000 + b"]" * 100_000, b"\x91" * 100_000 + b"\xc0", b"[]", b"3",
                              b'"status"', b"{}", b'{"cmd": null}', b"\xde\xff\xff", b"{" + b" " * 1000,
                              b'{"cmd": "status"} trailing', b"\x00"))


# ---- OSC ----------------------------------------------------------------------------------
def _s(b: bytes) -> bytes:
    b += b"\x00"
    return b + b"\x00" * (-len(b) % 4)


def _arg(rng: random.Random, tag: str, finite: bool) -> bytes:
    if tag == "i":
        return struct.pack(">i", rng.randint(-(2**31), 2**31 - 1))
    if tag == "f":
        return struct.pack(">f", rng.choice((3.4e38, -3.4e38, 0.5, -1.0, 1e-45) if finite else
                                            (math.nan, math.inf, -math.inf, 3.4e38, 0.5, -1.0, 1e-45)))
    if tag == "d":
        return struct.pack(">d", rng.choice((1e308, 0.25) if finite else (math.nan, math.inf, 1e308, 0.25)))
    if tag == "h":
        return struct.pack(">q", rng.randint(-(2**63), 2**63 - 1))
    if tag in "tm":
        return rng.randbytes(8 if tag == "t" else 4)
    if tag in "sS":
        return _s(rng.choice((b"jawOpen", b"Head", b"rig", b"idle", b"", b"x" * 300, b"\xff\xfe")))
    if tag == "b":
        n = rng.randrange(0, 40)
        return struct.pack(">i", rng.choice((n, -1, 2**31 - 1))) + rng.randbytes(n) + b"\x00" * (-n % 4)
    if tag in "cr":
        return rng.randbytes(4)
    return b""  # T F N I [ ]: no data


def _message(rng: random.Random, finite: bool) -> bytes:
    addr = rng.choice(OSC_ADDRESSES).encode()
    n = rng.randrange(0, 9)
    tags = "".join(rng.choice("ifsdhbtTFNI[]Scrm") for _ in range(n))
    if rng.random() < 0.3:
        tags = rng.choice(("sf", "s", "ff", "sfffffff", "f", "", "si", "sd", "ss", "fff"))
    body = b"".join(_arg(rng, t, finite) for t in tags)
    if rng.random() < 0.15:   # lie: tags claim more data than there is
        body = body[:rng.randrange(len(body) + 1)]
    return _s(addr) + _s(b"," + tags.encode()) + body


def _bundle(rng: random.Random, depth: int, finite: bool) -> bytes:
    out = b"#bundle\x00" + rng.randbytes(8)
    for _ in range(rng.randrange(0, 5)):
        el = _bundle(rng, depth + 1, finite) if depth < 12 and rng.random() < 0.4 else _message(rng, finite)
        size = len(el)
        if rng.random() < 0.1:
            size = rng.choice((size + 4, size - 1, -4, 2**31 - 1, 0))
        out += struct.pack(">i", size) + el
    return out


def osc_datagrams(rng: random.Random, n: int, finite: bool = False) -> Iterator[bytes]:
    """``n`` datagrams (each at most 16 KB: the daemon's default limit is tested apart);
    ``finite``: no NaN or infinite float arguments."""
    for _ in range(n):
        kind = rng.randrange(10)
        if kind < 5:
            d = _message(rng, finite)
        elif kind < 8:
            d = _bundle(rng, 0, finite)
        elif kind == 8:
            d = _message(rng, finite) if rng.random() < 0.5 else _bundle(rng, 0, finite)
            d = d[:rng.randrange(len(d) + 1)]
        else:
            d = rng.randbytes(rng.randrange(0, 200))
        yield d[:16000]


def non_finite_requests() -> Iterator[dict[str, Any]]:
    """Every command with each of its fields set to NaN, +inf, -inf and 1e308 in turn (the
    other fields valid-looking), in a fixed order."""
    plausible: dict[str, Any] = {"name": "rig", "x": 0.5, "y": 0.5, "priority": 0, "weight": 1.0,
                                 "fade_ms": 100.0, "stale_ms": 500.0, "hold": True,
                                 "weights": {"jawOpen": 0.5}, "args": {"args": [0.5]}}
    for cmd, fields in COMMANDS.items():
        if cmd == "reload":
            continue
        for f in fields:
            for bad in (math.nan, math.inf, -math.inf, 1e308):
                req: dict[str, Any] = {"cmd": cmd, **{k: plausible[k] for k in fields if k in plausible}}
                if f == "weights":
                    req[f] = {"jawOpen": bad}
                elif f == "args":
                    req[f] = {"args": [bad, bad]} if cmd != "source.command" else {"x": bad, "y": 0.5}
                else:
                    req[f] = bad
                if cmd == "source.command":
                    req.update(name="rig", command="point")
                yield req
