"""The real peers faced.testing's sink suite sends to (re-exported by faced.testing).

Each receiver listens on a free loopback port and decodes what arrives with a library or
tool faced did not write (msgpack, python-osc, liblo's ``oscdump``, ``struct`` following
protocol/livelink.md) into one ``{ARKit name: value}`` map per frame.
"""

from __future__ import annotations

import os
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable

__all__ = ["Receiver", "ZmqReceiver", "UdpReceiver", "OscdumpReceiver", "decode_vmc", "decode_livelink",
           "free_port", "free_udp_port", "end_process", "die_with_parent"]

_PR_SET_PDEATHSIG = 1


def die_with_parent(sig: int = signal.SIGTERM) -> Callable[[], None] | None:
    """A ``preexec_fn`` that makes the child receive ``sig`` when this process dies.

    ``end_process`` ends a child when a test finishes or fails; this covers the test
    process itself being killed (SIGKILL from outside, an OOM kill), which runs no
    cleanup at all and used to leave daemons running with parent pid 1.  Linux's
    parent-death signal fires when the *thread* that started the child ends, so it is
    only set from the main thread (None elsewhere, and off Linux): a child started from
    a worker thread is still ended by PID, just not guarded.
    """
    if not sys.platform.startswith("linux") or threading.current_thread() is not threading.main_thread():
        return None
    import ctypes

    prctl = ctypes.CDLL(None, use_errno=True).prctl  # resolved before the fork
    prctl.argtypes = [ctypes.c_int, ctypes.c_ulong, ctypes.c_ulong, ctypes.c_ulong, ctypes.c_ulong]
    parent = os.getpid()

    def preexec() -> None:
        prctl(_PR_SET_PDEATHSIG, int(sig), 0, 0, 0)
        if os.getppid() != parent:  # the parent died before the signal was armed
            os._exit(1)

    return preexec


def end_process(proc: subprocess.Popen, sig: int = signal.SIGTERM, timeout: float = 5.0,
                group: bool = False) -> int | None:
    """End a child by its PID (or its process group with ``group``): ``sig``, then SIGKILL
    after ``timeout`` seconds.  Returns its exit code; a child that already ended is fine."""
    kill = os.killpg if group else os.kill
    if proc.poll() is None:
        try:
            kill(proc.pid, sig)
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            try:
                kill(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            proc.wait(5)
        except ProcessLookupError:
            pass
    return proc.returncode


# Ports are drawn below the kernel's ephemeral range (net.ipv4.ip_local_port_range, 32768-60999 by
# default): a port that bind(0) handed out and released is in that range, where any process's next
# outgoing connection may take it before the daemon under test binds it.  Below the range only an
# explicit bind can, so a random draw there (checked free for TCP and UDP, never handed out twice
# by this process) leaves only another test run binding the same port in the same moment.
_PORT_LOW, _PORT_HIGH = 20000, 32000
_handed_out: set[int] = set()
_port_lock = threading.Lock()


def _ephemeral_range() -> tuple[int, int]:
    try:
        with open("/proc/sys/net/ipv4/ip_local_port_range") as f:
            low, high = (int(v) for v in f.read().split())
        return low, high
    except (OSError, ValueError):
        return 32768, 60999


def _bindable(port: int) -> bool:
    for kind in (socket.SOCK_STREAM, socket.SOCK_DGRAM):
        with socket.socket(socket.AF_INET, kind) as s:
            try:
                s.bind(("127.0.0.1", port))
            except OSError:
                return False
    return True


def free_port() -> int:
    """A loopback port, free for TCP and UDP a moment ago, outside the kernel's ephemeral
    range (so no outgoing connection can take it before it is bound) and not returned
    before by this process."""
    import random

    eph_low, eph_high = _ephemeral_range()
    candidates = [p for p in range(_PORT_LOW, _PORT_HIGH) if not eph_low <= p <= eph_high]
    rng = random.SystemRandom()
    with _port_lock:
        for _ in range(200):
            port = rng.choice(candidates) if candidates else 0
            if port and port not in _handed_out and _bindable(port):
                _handed_out.add(port)
                return port
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:  # every draw taken: the kernel's pick
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def free_udp_port() -> int:
    """A UDP port, chosen as ``free_port`` chooses (the same pool: free for both kinds)."""
    return free_port()


class Receiver:
    """Where a sink under test sends; ``frames`` returns what arrived, decoded."""

    def __enter__(self) -> Receiver:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None: ...

    def frames(self, timeout: float) -> list[dict[str, float]]:
        """Every frame decoded since the last call; waits up to ``timeout`` for the first."""
        raise NotImplementedError


class ZmqReceiver(Receiver):
    """A ZeroMQ SUB socket on ``endpoint`` (a free loopback port), topic ``frame``."""

    def __init__(self, endpoint: str | None = None) -> None:
        import zmq

        from faced.runtime.binds import ipv6

        self.endpoint = endpoint or f"tcp://127.0.0.1:{free_port()}"
        self._sock: zmq.Socket[bytes] = zmq.Context.instance().socket(zmq.SUB)
        self._sock.setsockopt(zmq.LINGER, 0)
        self._sock.setsockopt(zmq.IPV6, ipv6(self.endpoint))
        self._sock.setsockopt(zmq.SUBSCRIBE, b"frame")
        self._sock.connect(self.endpoint)

    def frames(self, timeout: float) -> list[dict[str, float]]:
        import msgpack

        out: list[dict[str, float]] = []
        wait_ms = int(timeout * 1000)
        while self._sock.poll(wait_ms):
            topic, body, *_ = self._sock.recv_multipart()
            out.append({str(k): float(v) for k, v in msgpack.unpackb(body, raw=False)["weights"].items()})
            wait_ms = 0
        return out

    def close(self) -> None:
        self._sock.close(0)


def decode_vmc(data: bytes) -> dict[str, float]:
    """One VMC bundle -> its /VMC/Ext/Blend/Val weights, read by python-osc."""
    from pythonosc.osc_bundle import OscBundle
    from pythonosc.osc_message import OscMessage

    msgs = list(OscBundle(data)) if OscBundle.dgram_is_bundle(data) else [OscMessage(data)]
    return {m.params[0]: float(m.params[1]) for m in msgs if m.address == "/VMC/Ext/Blend/Val"}


def decode_livelink(data: bytes) -> dict[str, float]:
    """One Live Link Face packet (protocol/livelink.md, big-endian) -> the 52 ARKit curves."""
    from faced.channels import ARKIT_NAMES

    assert data[0] == 6, f"packet version {data[0]}, expected 6"
    i = 1
    for _ in range(2):  # device id, subject name: int32 length + UTF-8
        i += 4 + struct.unpack_from(">i", data, i)[0]
    i += 16  # frame number, sub-frame, rate numerator, rate denominator
    assert data[i] == 61, f"curve count {data[i]}, expected 61"
    curves = struct.unpack_from(">61f", data, i + 1)
    assert len(data) == i + 1 + 61 * 4, f"{len(data)} bytes, expected {i + 1 + 61 * 4}"
    return dict(zip(ARKIT_NAMES, curves[:52]))


class UdpReceiver(Receiver):
    """A UDP socket bound to a free loopback port (``target`` = "127.0.0.1:PORT");
    ``decode`` turns one datagram into {name: value} (decode_vmc, decode_livelink)."""

    def __init__(self, decode: Callable[[bytes], dict[str, float]]) -> None:
        self._decode = decode
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.bind(("127.0.0.1", 0))
        self.port = self._sock.getsockname()[1]
        self.target = f"127.0.0.1:{self.port}"

    def frames(self, timeout: float) -> list[dict[str, float]]:
        """Waits up to ``timeout`` for a first datagram, then takes what follows until 50 ms
        pass with nothing or ``timeout`` is up (a steady stream never keeps it longer)."""
        out: list[dict[str, float]] = []
        deadline = time.monotonic() + timeout
        while (left := deadline - time.monotonic()) > 0:
            self._sock.settimeout(min(left, 0.05) if out else left)
            try:
                data = self._sock.recv(65536)
            except (TimeoutError, BlockingIOError):
                break
            out.append(self._decode(data))
        return out

    def close(self) -> None:
        self._sock.close()


class OscdumpReceiver(Receiver):
    """liblo's ``oscdump`` on a UDP port (a free one unless given): one frame per
    /VMC/Ext/Blend/Apply.  Its output goes to a file of its own (``path``, in a fresh
    temporary directory unless given) that is read through a separate descriptor, so
    reading never moves the position oscdump writes at."""

    def __init__(self, port: int | None = None, path: str | os.PathLike[str] | None = None) -> None:
        self.port = port or free_udp_port()
        self.target = f"127.0.0.1:{self.port}"
        self._tmp: tempfile.TemporaryDirectory[str] | None = None
        if path is None:
            self._tmp = tempfile.TemporaryDirectory(prefix="faced-oscdump-")
            path = os.path.join(self._tmp.name, "oscdump.txt")
        self.path = os.fspath(path)
        self._out = open(self.path, "wb")
        self.proc = subprocess.Popen(["oscdump", "-L", str(self.port)], stdout=self._out,
                                     stderr=subprocess.STDOUT, start_new_session=True,
                                     preexec_fn=die_with_parent())
        self._read = 0
        self._pending: dict[str, float] = {}
        time.sleep(0.2)  # let it bind before the first datagram

    def frames(self, timeout: float) -> list[dict[str, float]]:
        out: list[dict[str, float]] = []
        deadline = time.monotonic() + timeout
        while not out and time.monotonic() < deadline:
            time.sleep(0.05)
            with open(self.path, "rb") as f:
                f.seek(self._read)
                data = f.read()
            end = data.rfind(b"\n") + 1
            self._read += end
            for line in data[:end].decode(errors="replace").splitlines():
                parts = line.split()
                if len(parts) >= 5 and parts[1] == "/VMC/Ext/Blend/Val" and parts[2] == "sf":
                    self._pending[parts[3].strip('"')] = float(parts[4])
                elif len(parts) >= 2 and parts[1] == "/VMC/Ext/Blend/Apply":
                    out.append(self._pending)
                    self._pending = {}
        return out

    def lines(self) -> list[str]:
        """Everything oscdump printed so far, one line per OSC message."""
        with open(self.path, "rb") as f:
            return f.read().decode(errors="replace").splitlines()

    def wait_lines(self, pred: Callable[[list[str]], bool], timeout: float = 5.0) -> list[str]:
        """:meth:`lines` once ``pred(lines)`` holds, or as they are after ``timeout`` s."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            lines = self.lines()
            if pred(lines):
                return lines
            time.sleep(0.05)
        return self.lines()

    def close(self) -> None:
        end_process(self.proc)
        self._out.close()
        if self._tmp is not None:
            self._tmp.cleanup()
            self._tmp = None
