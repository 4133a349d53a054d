"""Daemon test pieces shared by the runtime tests (faults, confinement, CURVE): CURVE
keys, a daemon whose clients carry keys, a subscriber thread that records every
sequence number, and process probes.  PulseAudio is in tests/support/audio.py."""

from __future__ import annotations

import os
import threading
import time
from pathlib import Path

import pytest

from faced.client import Control, Subscriber
from faced.commands.keys import make_keys
from faced.runtime.curve import ClientKeys, client_keys
from faced.testing import DaemonProcess


class CurveDaemon(DaemonProcess):
    """A DaemonProcess whose own helper clients (readiness, ctl) use ``keys``."""

    def __init__(self, keys: ClientKeys | None, **kw) -> None:
        self.curve = keys
        super().__init__(**kw)

    def subscriber(self, topics=("frame", "status")) -> Subscriber:
        return Subscriber(self.zmq_endpoint, topics, curve=self.curve)

    def control(self) -> Control:
        return Control(self.control_endpoint, curve=self.curve)


class Keys:
    """A daemon key pair, an allow-list directory, and clients made on demand."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self.server_public, self.server_secret = make_keys(str(root / "server"), "daemon")
        self.allowed = root / "allowed"
        self.allowed.mkdir()

    def client(self, name: str, allow: bool = True) -> ClientKeys:
        pub, sec = make_keys(str(self.root / "clients"), name)
        if allow:
            (self.allowed / f"{name}.key").write_bytes(Path(pub).read_bytes())
        return client_keys(sec, self.server_public)

    def allow(self, name: str) -> None:
        src = self.root / "clients" / f"{name}.key"
        (self.allowed / f"{name}.key").write_bytes(src.read_bytes())

    def toml(self, tables=("control", "sinks.zmq")) -> str:
        return "".join(f'[{t}]\ncurve_secret_key = "{self.server_secret}"\ncurve_clients = "{self.allowed}"\n'
                       for t in tables)


@pytest.fixture
def keys(tmp_path) -> Keys:
    return Keys(tmp_path / "keys")


class SeqRecorder:
    """Subscribes on its own thread and keeps every frame sequence number it receives."""

    def __init__(self, endpoint: str, curve: ClientKeys | None = None) -> None:
        self.seqs: list[int] = []
        self.bad = 0
        self._stop = threading.Event()
        self._sub = Subscriber(endpoint, ("frame",), hwm=100_000, curve=curve)
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            f = self._sub.next_frame(timeout=0.2)
            if f is not None:
                self.seqs.append(f["seq"])

    def wait_frames(self, n: int, timeout: float = 10.0) -> bool:
        deadline = time.monotonic() + timeout
        start = len(self.seqs)
        while time.monotonic() < deadline:
            if len(self.seqs) - start >= n:
                return True
            time.sleep(0.05)
        return False

    def gaps(self) -> list[tuple[int, int]]:
        return [(a, b) for a, b in zip(self.seqs, self.seqs[1:]) if b != a + 1]

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(5)
        self._sub.close()


def child_pids(pid: int) -> list[int]:
    """Direct children of a process (from /proc)."""
    out = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            out += [int(c) for c in (task / "children").read_text().split()]
        except OSError:
            pass
    return out


def proc_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:
        return Path(f"/proc/{pid}/stat").read_text().split(") ", 1)[1][0] != "Z"
    except OSError:
        return False


@pytest.fixture
def curve_daemon():
    """curve_daemon(keys_or_None, **DaemonProcess kwargs) -> a started CurveDaemon (stopped at the end)."""
    made: list[CurveDaemon] = []

    def start(client: ClientKeys | None, **kw) -> CurveDaemon:
        d = CurveDaemon(client, **kw)
        made.append(d)
        return d.start()

    yield start
    for d in made:
        d.stop()
        d._tmp.cleanup()


@pytest.fixture
def seq_recorder():
    """seq_recorder(endpoint, curve=None) -> a SeqRecorder (stopped at the end)."""
    made: list[SeqRecorder] = []

    def start(endpoint: str, curve: ClientKeys | None = None) -> SeqRecorder:
        r = SeqRecorder(endpoint, curve)
        made.append(r)
        return r

    yield start
    for r in made:
        r.stop()
