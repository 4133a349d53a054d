"""Test helpers that users and our own tests share: a real daemon on free ports.

``DaemonProcess`` starts ``faced run`` as a child process with a TOML config of its own
(endpoints on free loopback ports, plus whatever the test adds), waits until it
publishes, and ends it by PID on exit - also when the test fails::

    with DaemonProcess(extra='[sources.constant]\\nweights = { jawOpen = 0.5 }') as d:
        with d.subscriber() as sub:
            frame = sub.next_frame(timeout=2)
        d.ctl("source.disable", name="idle")
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path
from typing import Any

from faced.client import Control, Subscriber

__all__ = ["DaemonProcess", "free_port", "free_udp_port"]


def free_port() -> int:
    """A TCP port that was free on 127.0.0.1 a moment ago."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class DaemonProcess:
    """A real ``faced run`` child process on free ports.

    Attributes after start: ``zmq_endpoint``, ``control_endpoint``, ``osc_in_port`` (the
    daemon's OSC input), ``vmc_ports`` (UDP ports the VMC sink sends to; pass
    ``vmc_ports=[...]`` to choose them, default one free port), ``config_path``,
    ``proc``, ``log_path``.  ``extra`` is TOML text appended to the generated config
    (it may add sources, sinks or keys of any table the generated part does not set);
    ``disable`` lists default sources to disable (e.g. ["idle"] for steady values).
    """

    def __init__(self, extra: str = "", rate_hz: float = 60.0, vmc_ports: list[int] | None = None,
                 disable: tuple[str, ...] = (), args: tuple[str, ...] = (), env: dict | None = None,
                 ready_timeout: float = 30.0, replace_defaults: bool = False) -> None:
        self.extra = extra
        self.rate_hz = rate_hz
        self.vmc_ports = list(vmc_ports) if vmc_ports is not None else [free_udp_port()]
        self.disable = disable
        self.args = args
        self.env = env
        self.ready_timeout = ready_timeout
        self.proc: subprocess.Popen | None = None
        self._tmp = tempfile.TemporaryDirectory(prefix="faced-test-")
        self.dir = Path(self._tmp.name)
        self.log_path = self.dir / "daemon.log"
        zmq_port, ctl_port = free_port(), free_port()
        self.zmq_endpoint = f"tcp://127.0.0.1:{zmq_port}"
        self.control_endpoint = f"tcp://127.0.0.1:{ctl_port}"
        self.osc_in_port = free_udp_port()
        self.config_path = self.dir / "faced.toml"
        self.config_path.write_text(self.config_text())

    def config_data(self) -> dict:
        """The generated config (free ports, plain logs) merged with ``extra``."""
        from faced.config import merge

        base: dict = {
            "daemon": {"rate_hz": self.rate_hz, "log_format": "plain"},
            "control": {"endpoint": self.control_endpoint},
            "osc_input": {"host": "127.0.0.1", "port": self.osc_in_port},
            "sinks": {"zmq": {"endpoints": [self.zmq_endpoint]},
                      "vmc": {"targets": [f"127.0.0.1:{p}" for p in self.vmc_ports]}},
            "sources": {name: {"enabled": False} for name in self.disable},
        }
        return merge(base, tomllib.loads(self.extra) if self.extra else {})

    def config_text(self) -> str:
        from tomli_w import dumps

        return dumps(self.config_data()) + "\n"

    # ---- lifecycle ---------------------------------------------------------------------
    def start(self) -> DaemonProcess:
        env = {**os.environ, **(self.env or {})}
        env.setdefault("PYTHONUNBUFFERED", "1")
        self._log = open(self.log_path, "wb")
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "faced", "run", "--config", str(self.config_path), *self.args],
            stdout=self._log, stderr=subprocess.STDOUT, env=env, start_new_session=True)
        try:
            self.wait_ready(self.ready_timeout)
        except BaseException:
            self.stop()
            raise
        return self

    def wait_ready(self, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        with self.subscriber(topics=("frame",)) as sub:
            while time.monotonic() < deadline:
                if self.proc.poll() is not None:
                    raise RuntimeError(f"faced exited with {self.proc.returncode}:\n{self.log()}")
                if sub.next_frame(timeout=0.2) is not None:
                    break
            else:
                raise TimeoutError(f"faced published nothing within {timeout} s:\n{self.log()}")
        with self.control() as c:
            while time.monotonic() < deadline:
                try:
                    if c.request("help").get("ok"):
                        return
                except Exception:  # noqa: BLE001 - not bound yet
                    time.sleep(0.1)
        raise TimeoutError(f"faced control endpoint did not answer:\n{self.log()}")

    def stop(self, sig: int = signal.SIGTERM, timeout: float = 10.0) -> int | None:
        """End the daemon by PID (SIGTERM, then SIGKILL); returns its exit code."""
        if self.proc is None:
            return None
        if self.proc.poll() is None:
            try:
                os.kill(self.proc.pid, sig)
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                os.kill(self.proc.pid, signal.SIGKILL)
                self.proc.wait(5)
            except ProcessLookupError:
                pass
        self._log.close()
        return self.proc.returncode

    def signal(self, sig: int) -> None:
        assert self.proc is not None
        os.kill(self.proc.pid, sig)

    def log(self) -> str:
        try:
            return self.log_path.read_text(errors="replace")
        except OSError:
            return ""

    def __enter__(self) -> DaemonProcess:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
        self._tmp.cleanup()

    # ---- clients -------------------------------------------------------------------------
    def subscriber(self, topics: tuple[str, ...] = ("frame", "status")) -> Subscriber:
        return Subscriber(self.zmq_endpoint, topics)

    def control(self) -> Control:
        return Control(self.control_endpoint)

    def ctl(self, cmd: str, **args: Any) -> dict[str, Any]:
        """One control request; returns the reply map."""
        with self.control() as c:
            return c.request(cmd, **args)

    def send_osc(self, data: bytes) -> None:
        """Send one datagram to the daemon's OSC input."""
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.sendto(data, ("127.0.0.1", self.osc_in_port))


# ---- conformance suites ------------------------------------------------------------------
def check_source(cls: type, options: Any = None, ticks: int = 30) -> None:
    """The contract every Source adapter keeps (raises AssertionError with what broke).

    start and stop are idempotent; ``sample`` returns at once with None or a well-formed
    Sample (length-59 vectors, finite values in the channel bounds, confidence in [0, 1]);
    ``health`` has state/message/counters; an unknown command raises ControlError; a
    source whose device is absent reports ``waiting`` or ``error`` instead of raising.
    """
    import numpy as np

    from faced import channels
    from faced.core.frame import Sample
    from faced.errors import ControlError
    from faced.sources.base import Source, SourceContext

    assert issubclass(cls, Source), f"{cls} is not a Source"
    assert isinstance(cls.kind, str) and cls.kind != "?", f"{cls.__name__}.kind is not set"
    opts = options if options is not None else cls.Options()
    clock = [100.0]
    src = cls("conformance", opts, SourceContext(clock=lambda: clock[0]))
    h = src.health()
    assert h["state"] == "stopped", h
    src.start()
    src.start()
    h = src.health()
    for key in ("kind", "state", "message", "counters"):
        assert key in h, f"health lacks {key!r}: {h}"
    assert h["state"] in ("ok", "waiting", "error", "starting"), h
    if h["state"] in ("waiting", "error"):
        assert h["message"], f"state {h['state']} must say why: {h}"
    for i in range(ticks):
        clock[0] = 100.0 + i / 60.0
        t0 = time.perf_counter()
        s = src.sample(clock[0])
        assert time.perf_counter() - t0 < 0.5, "sample() must not block"
        if s is None:
            continue
        assert isinstance(s, Sample)
        assert s.values.shape == (channels.N_CHANNELS,) and s.mask.shape == (channels.N_CHANNELS,)
        assert s.mask.dtype == bool
        v = s.values[s.mask]
        assert np.all(np.isfinite(v)), "non-finite values"
        assert np.all(v >= channels.LOWER[s.mask] - 1e-9) and np.all(v <= channels.UPPER[s.mask] + 1e-9), \
            "values out of channel bounds"
        assert 0.0 <= s.confidence <= 1.0
        assert isinstance(s.extra, dict)
    try:
        src.command("no.such.command.at.all", {})
    except ControlError:
        pass
    else:
        raise AssertionError("an unknown command must raise ControlError")
    src.stop()
    src.stop()
    assert src.health()["state"] == "stopped"


def check_sink(cls: type, options: Any = None) -> None:
    """The contract every Sink adapter keeps: open/close idempotent, ``send`` never raises
    and is counted, ``send_status`` never raises, health has counters."""
    import numpy as np

    from faced import channels
    from faced.core.frame import FusedFrame
    from faced.sinks.base import Sink

    assert issubclass(cls, Sink), f"{cls} is not a Sink"
    sink = cls("conformance", options if options is not None else cls.Options())
    frame = FusedFrame(1, time.time(), 10.0, np.zeros(channels.N_CHANNELS), np.zeros(channels.N_CHANNELS, bool),
                       dict.fromkeys(channels.REGION_NAMES), {})
    sink.send(frame)  # not open: ignored
    sink.open()
    sink.open()
    for i in range(5):
        sink.send(FusedFrame(i + 2, time.time(), 10.0 + i, np.full(channels.N_CHANNELS, 0.5),
                             np.ones(channels.N_CHANNELS, bool), dict.fromkeys(channels.REGION_NAMES), {"x": 1.0}))
    sink.send_status({"t": time.time()})
    h = sink.health()
    assert h["open"] is True
    c = h["counters"]
    assert c["frames"] + c["dropped"] + c["errors"] == 5, c
    sink.close()
    sink.close()
    assert sink.health()["open"] is False
