"""Fixtures for the engine clients' tests: tool lookup, free ports, child processes that
are always ended by PID, a python-osc VMC sender, and golden vectors."""

from __future__ import annotations

import contextlib
import json
import queue
import socket
import subprocess
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from faced.testing import die_with_parent, end_process, free_udp_port  # noqa: F401 - tests reach them as eng.*
from support.tools import require_tool  # noqa: F401 - eng.require_tool

ROOT = Path(__file__).resolve().parents[2]
GOLDEN = ROOT / "protocol" / "golden"


class Child:
    """A child process whose stdout lines are read on a thread into a queue."""

    def __init__(self, argv: list[str], env: dict | None = None, cwd: Path | None = None) -> None:
        self.argv = argv
        self.proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                     env=env, cwd=cwd, start_new_session=True,
                                     preexec_fn=die_with_parent())
        self.lines: queue.Queue[str | None] = queue.Queue()
        self.all_lines: list[str] = []
        self._stderr: list[str] = []
        threading.Thread(target=self._pump, args=(self.proc.stdout, True), daemon=True).start()
        threading.Thread(target=self._pump, args=(self.proc.stderr, False), daemon=True).start()

    def _pump(self, stream, is_out: bool) -> None:
        for line in stream:
            if is_out:
                self.all_lines.append(line.rstrip("\n"))
                self.lines.put(line.rstrip("\n"))
            else:
                self._stderr.append(line)
        if is_out:
            self.lines.put(None)

    @property
    def stderr(self) -> str:
        return "".join(self._stderr[-200:])

    def json_lines(self, timeout: float, until=lambda obj: False) -> Iterator[dict]:
        """Yield stdout lines that parse as JSON objects until ``until(obj)`` or EOF/timeout."""
        deadline = time.monotonic() + timeout
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise AssertionError(f"timeout after {timeout} s waiting for {self.argv[0]} output; "
                                     f"stdout so far: {self.all_lines[-5:]}; stderr: {self.stderr}")
            try:
                line = self.lines.get(timeout=left)
            except queue.Empty:
                continue
            if line is None:
                return
            line = line.strip()
            if not line.startswith("{"):
                continue
            obj = json.loads(line)
            yield obj
            if until(obj):
                return

    def stop(self) -> None:
        end_process(self.proc, group=True)


@contextlib.contextmanager
def child(argv: list[str], **kw) -> Iterator[Child]:
    c = Child(argv, **kw)
    try:
        yield c
    finally:
        c.stop()


def vmc_bundle(weights: dict[str, float], t: float, head: tuple[float, ...] | None = None,
               eyes: tuple[tuple[float, ...], tuple[float, ...]] | None = None) -> bytes:
    """One VMC Performer bundle built with python-osc (a library we did not write)."""
    from pythonosc.osc_bundle_builder import IMMEDIATELY, OscBundleBuilder
    from pythonosc.osc_message_builder import OscMessageBuilder

    b = OscBundleBuilder(IMMEDIATELY)

    def add(address: str, *args, types: str | None = None) -> None:
        m = OscMessageBuilder(address)
        for i, a in enumerate(args):
            m.add_arg(a, types[i] if types else None)
        b.add_content(m.build())

    add("/VMC/Ext/OK", 1, types="i")
    add("/VMC/Ext/T", float(t), types="f")
    for name, value in weights.items():
        add("/VMC/Ext/Blend/Val", name, float(value), types="sf")
    add("/VMC/Ext/Blend/Apply")
    if head is not None:
        add("/VMC/Ext/Bone/Pos", "Head", *map(float, head), types="sfffffff")
    if eyes is not None:
        add("/VMC/Ext/Bone/Pos", "LeftEye", *map(float, eyes[0]), types="sfffffff")
        add("/VMC/Ext/Bone/Pos", "RightEye", *map(float, eyes[1]), types="sfffffff")
    return b.build().dgram


class Sender:
    """Sends VMC bundles to a port on a thread until stopped (a stand-in Performer)."""

    def __init__(self, port: int, packet: bytes | list[bytes], rate_hz: float = 100.0) -> None:
        self.port, self.period = port, 1.0 / rate_hz
        self.packets = packet if isinstance(packet, list) else [packet]
        self.sent = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            while not self._stop.is_set():
                s.sendto(self.packets[self.sent % len(self.packets)], ("127.0.0.1", self.port))
                self.sent += 1
                self._stop.wait(self.period)

    def __enter__(self) -> Sender:
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join(2)


#: Blendshape name -> matching key, shared by every client's table test.
NAME_KEYS = {
    "eyeBlinkLeft": "eyeblinkleft",
    "EyeBlinkLeft": "eyeblinkleft",
    "eyeBlink_L": "eyeblinkleft",
    "eyeBlink_R": "eyeblinkright",
    "EYEBLINK_LEFT": "eyeblinkleft",
    "eyeBlink.L": "eyeblinkleft",
    "blendShape1.jawOpen": "jawopen",
    "Facial_Blends.Blink_Left": "blinkleft",
    "mouthRollLower": "mouthrolllower",  # ends in "r" but has no separator: not a side
    "Jaw_Open": "jawopen",
    "A": "a",
}


#: Malformed datagrams -> a phrase the decoder's error must contain (C# and GDScript alike).
BAD_PACKETS = {
    "empty": (b"", "too short"),
    "not_osc": (b"GET / HTTP/1.1\r\n", "neither a message"),
    "no_nul": (b"/abc", "no NUL"),
    "bad_tag": (b"/a\x00\x00,q\x00\x00", "unsupported type tag 'q'"),
    "short_float": (b"/a\x00\x00,f\x00\x00\x00\x00", "needs 4 bytes"),
    "bad_size": (b"#bundle\x00" + b"\x00" * 7 + b"\x01" + b"\x00\x00\x01\x00/a\x00\x00", "bundle element size 256"),
    "fake_bundle": (b"#bundlX\x00" + b"\x00" * 8, "not '#bundle'"),
}


def golden_osc_vectors() -> list[tuple[Path, dict]]:
    """Golden OSC/VMC vectors in protocol/golden: (bin path, its JSON description)."""
    out = []
    if not GOLDEN.is_dir():
        return out
    for bin_path in sorted(GOLDEN.glob("*.bin")):
        desc_path = bin_path.with_suffix(".json")
        if not desc_path.is_file():
            continue
        desc = json.loads(desc_path.read_text())
        data = bin_path.read_bytes()
        if data.startswith(b"#bundle\x00") or data.startswith(b"/"):
            out.append((bin_path, desc))
    return out


def float32(x: float) -> float:
    import struct
    return struct.unpack(">f", struct.pack(">f", x))[0]


@pytest.fixture(scope="session")
def eng():
    """This module's helpers (test modules cannot import conftest under importlib mode)."""
    import sys
    return sys.modules[__name__]


def check_golden_osc(path: Path, desc: dict, got: dict) -> None:
    """Compare a client's decoding of a golden OSC vector with its JSON description.

    ``got``: ``{"messages": [{"address", "tags", "args"}], "frame": {...}}`` as the C# and
    GDScript test drivers print it.  Floats compare after rounding to float32 (the wire
    type), so printing precision does not matter.
    """
    assert "error" not in got, f"{path.name}: {got.get('error')}"
    want = desc["messages"]
    assert len(got["messages"]) == len(want), f"{path.name}: {len(got['messages'])} messages, want {len(want)}"
    for i, (g, w) in enumerate(zip(got["messages"], want)):
        where = f"{path.name} message {i} ({w['address']})"
        assert g["address"] == w["address"], where
        assert g["tags"] == w["types"], where
        assert len(g["args"]) == len(w["args"]), where
        for tag, ga, wa in zip(w["types"], g["args"], w["args"]):
            if tag == "f":
                assert float32(ga) == float32(wa), f"{where}: {ga} != {wa}"
            else:
                assert ga == wa, f"{where}: {ga!r} != {wa!r}"
    # The VMC meaning: the weights applied and the bone poses.
    weights = {m["args"][0]: m["args"][1] for m in want if m["address"] == "/VMC/Ext/Blend/Val"}
    frame = got["frame"]
    assert frame is not None, f"{path.name}: no frame assembled"
    assert {k: float32(v) for k, v in frame["weights"].items()} == {k: float32(v) for k, v in weights.items()}
    bones = {m["args"][0]: m["args"][1:] for m in want if m["address"] == "/VMC/Ext/Bone/Pos"}
    for bone, key in (("Head", "head"), ("LeftEye", "left_eye"), ("RightEye", "right_eye")):
        if bone in bones:
            assert [float32(x) for x in frame[key]] == [float32(x) for x in bones[bone]], f"{path.name} {bone}"
        else:
            assert frame[key] is None, f"{path.name}: {bone} decoded but not sent"


def golden_frame_vectors() -> list[tuple[Path, dict]]:
    """Golden ZeroMQ frame bodies (msgpack) in protocol/golden: (bin path, {topic, body})."""
    out = []
    for desc_path in sorted(GOLDEN.glob("zmq_*.json")):
        desc = json.loads(desc_path.read_text())
        if desc.get("topic") == "frame":
            out.append((desc_path.with_suffix(".bin"), desc))
    return out


def nested_types_bundle(args: list[tuple[object, str]]) -> bytes:
    """python-osc's bytes for a bundle holding ``/first`` (no arguments) and a nested bundle
    with one ``/types`` message carrying ``args`` as (value, OSC type tag) pairs."""
    from pythonosc.osc_bundle_builder import IMMEDIATELY, OscBundleBuilder
    from pythonosc.osc_message_builder import OscMessageBuilder

    inner = OscBundleBuilder(IMMEDIATELY)
    m = OscMessageBuilder("/types")
    for value, tag in args:
        m.add_arg(value, tag)
    inner.add_content(m.build())
    outer = OscBundleBuilder(IMMEDIATELY)
    outer.add_content(OscMessageBuilder("/first").build())
    outer.add_content(inner.build())
    return outer.build().dgram
