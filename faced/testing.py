"""Test helpers that users and our own tests share: a real daemon on free ports.

``DaemonProcess`` starts ``faced run`` as a child process with a TOML config of its own
(endpoints on free loopback ports, plus whatever the test adds), waits until it
publishes, and ends it by PID on exit - also when the test fails, and (Linux's parent-death
signal, ``die_with_parent``) when the test process itself is killed::

    with DaemonProcess(extra='[sources.constant]\\nweights = { jawOpen = 0.5 }') as d:
        with d.subscriber() as sub:
            frame = sub.next_frame(timeout=2)
        d.ctl("source.disable", name="idle")

The conformance suites every adapter must pass (like trio's ``check_two_way_stream``):
``check_source`` needs real samples from the source under options that make it produce
them, ``check_source_absent`` the behaviour without its device, and ``check_sink`` needs
the frames to arrive at a real receiver (``ZmqReceiver``, ``UdpReceiver`` with
``decode_vmc`` / ``decode_livelink``, ``OscdumpReceiver``; faced/testing_peers.py) and
decode to what was sent.  They raise AssertionError saying what broke (and refuse to run
under ``python -O``, which would strip their checks).
"""

from __future__ import annotations

import math
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

from faced.client import Control, Subscriber
from faced.testing_peers import (OscdumpReceiver, Receiver, UdpReceiver, ZmqReceiver, decode_livelink,
                                 decode_vmc, die_with_parent, end_process, free_port, free_udp_port)

__all__ = ["DaemonProcess", "free_port", "free_udp_port", "check_source", "check_source_absent", "check_sink",
           "Receiver", "ZmqReceiver", "UdpReceiver", "OscdumpReceiver", "decode_vmc", "decode_livelink",
           "end_process", "die_with_parent"]


class DaemonProcess:
    """A real ``faced run`` child process on free ports.

    Attributes after start: ``zmq_endpoint``, ``control_endpoint``, ``osc_in_port`` (the
    daemon's OSC input), ``vmc_ports`` (UDP ports the VMC sink sends to; pass
    ``vmc_ports=[...]`` to choose them, default one free port), ``config_path``,
    ``proc``, ``log_path``.  ``extra`` is TOML text appended to the generated config
    (it may add sources, sinks or keys of any table the generated part does not set);
    ``disable`` lists default sources to disable (e.g. ["idle"] for steady values);
    ``prefix`` is a command the daemon runs under (``("setpriv", ...)``).
    """

    def __init__(self, extra: str = "", rate_hz: float = 60.0, vmc_ports: list[int] | None = None,
                 disable: tuple[str, ...] = (), args: tuple[str, ...] = (), env: dict[str, str] | None = None,
                 ready_timeout: float = 30.0, replace_defaults: bool = False, prefix: tuple[str, ...] = ()) -> None:
        self.extra = extra
        self.rate_hz = rate_hz
        self.vmc_ports = list(vmc_ports) if vmc_ports is not None else [free_udp_port()]
        self.disable = disable
        self.args = args
        self.env = env
        self.ready_timeout = ready_timeout
        self.prefix = prefix   # a command the daemon runs under (e.g. setpriv ...)
        self.proc: subprocess.Popen[bytes] | None = None
        self._tmp = tempfile.TemporaryDirectory(prefix="faced-test-")
        self.dir = Path(self._tmp.name)
        self.log_path = self.dir / "daemon.log"
        zmq_port, ctl_port = free_port(), free_port()
        self.zmq_endpoint = f"tcp://127.0.0.1:{zmq_port}"
        self.control_endpoint = f"tcp://127.0.0.1:{ctl_port}"
        self.osc_in_port = free_udp_port()
        self.config_path = self.dir / "faced.toml"
        self.config_path.write_text(self.config_text())

    def config_data(self) -> dict[str, Any]:
        """The generated config (free ports, plain logs) merged with ``extra``."""
        from faced.config import merge

        base: dict[str, Any] = {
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
            [*self.prefix, sys.executable, "-m", "faced", "run", "--config", str(self.config_path), *self.args],
            stdout=self._log, stderr=subprocess.STDOUT, env=env, start_new_session=True,
            preexec_fn=die_with_parent())
        try:
            self.wait_ready(self.ready_timeout)
        except BaseException:
            self.stop()
            raise
        return self

    def wait_ready(self, timeout: float) -> None:
        assert self.proc is not None, "start() first"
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
        end_process(self.proc, sig, timeout)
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
def _check_sample(s: Any) -> None:
    import numpy as np

    from faced import channels
    from faced.core.frame import Sample

    assert isinstance(s, Sample), f"sample() returned {type(s).__name__}, not a Sample or None"
    assert s.values.shape == (channels.N_CHANNELS,) and s.mask.shape == (channels.N_CHANNELS,)
    assert s.mask.dtype == bool
    assert s.mask.any(), "a sample that covers no channel"
    v = s.values[s.mask]
    assert np.all(np.isfinite(v)), "non-finite values"
    assert np.all(v >= channels.LOWER[s.mask] - 1e-9) and np.all(v <= channels.UPPER[s.mask] + 1e-9), \
        "values out of channel bounds"
    assert 0.0 <= s.confidence <= 1.0, f"confidence {s.confidence}"
    assert math.isfinite(s.t), f"sample time {s.t}"
    assert isinstance(s.extra, dict)


def _need_asserts() -> None:
    if not __debug__:
        raise RuntimeError("the conformance suites check with assert: run them without python -O")


def _started(cls: type, options: Any) -> Any:
    from faced.sources.base import Source, SourceContext

    _need_asserts()
    assert issubclass(cls, Source), f"{cls} is not a Source"
    assert isinstance(cls.kind, str) and cls.kind != "?", f"{cls.__name__}.kind is not set"
    src = cls("conformance", options if options is not None else cls.Options(),
              SourceContext(clock=time.monotonic))
    assert src.health()["state"] == "stopped", src.health()
    src.start()
    src.start()
    h = src.health()
    for key in ("kind", "state", "message", "counters"):
        assert key in h, f"health lacks {key!r}: {h}"
    assert h["state"] in ("ok", "waiting", "error", "starting"), h
    if h["state"] in ("waiting", "error"):
        assert h["message"], f"state {h['state']} must say why: {h}"
    return src


def _stopped(src: Any) -> None:
    from faced.errors import ControlError

    try:
        src.command("no.such.command.at.all", {})
    except ControlError:
        pass
    else:
        raise AssertionError("an unknown command must raise ControlError")
    src.stop()
    src.stop()
    assert src.health()["state"] == "stopped"


def check_source(cls: type, options: Any = None, *, feed: Callable[[Any, float], None] | None = None,
                 samples: int = 3, timeout: float = 30.0) -> list[Any]:
    """The contract every Source adapter keeps (AssertionError saying what broke); returns
    the samples it produced.

    start and stop are idempotent; ``sample`` returns at once with None or a well-formed
    Sample (length-59 vectors covering some channel, finite values in the channel bounds,
    confidence in [0, 1]); health has state/message/counters; an unknown command raises
    ControlError.  ``options`` must make the source produce data (a video, a speech file,
    weights): the suite FAILS unless ``samples`` samples arrive within ``timeout``.
    ``feed(source, now)``, called before each ``sample``, plays the peer of a source that
    is driven from outside (the OSC input's calls on the external source).
    """
    src = _started(cls, options)
    got: list[Any] = []
    try:
        deadline = time.monotonic() + timeout
        while len(got) < samples and time.monotonic() < deadline:
            now = time.monotonic()
            if feed is not None:
                feed(src, now)
            t0 = time.perf_counter()
            s = src.sample(now)
            assert time.perf_counter() - t0 < 0.5, "sample() must not block"
            if s is not None:
                _check_sample(s)
                got.append(s)
            time.sleep(1 / 60)
        assert len(got) >= samples, (f"{cls.__name__} gave {len(got)} of {samples} samples in {timeout} s "
                                     f"with {options!r}; health {src.health()}")
        _stopped(src)
    finally:
        src.stop()
    return got


def check_source_absent(cls: type, options: Any, ticks: int = 20) -> None:
    """The contract of a source whose device is absent: start does not raise, health
    says ``waiting`` or ``error`` and why, and ``sample`` returns None at once."""
    src = _started(cls, options)
    try:
        for _ in range(ticks):
            t0 = time.perf_counter()
            assert src.sample(time.monotonic()) is None, "a source without its device gave a sample"
            assert time.perf_counter() - t0 < 0.5, "sample() must not block"
            time.sleep(0.01)
        h = src.health()
        assert h["state"] in ("waiting", "error") and h["message"], f"absent device not reported: {h}"
        _stopped(src)
    finally:
        src.stop()


def _frame(seq: int, k: int) -> Any:
    """Frame ``k`` of the sink suite: distinct float32-exact weights per channel and frame."""
    import numpy as np

    from faced import channels
    from faced.core.frame import FusedFrame

    v = np.zeros(channels.N_CHANNELS)
    v[:channels.N_ARKIT] = [((i * 7 + k * 13) % 64) / 64 for i in range(channels.N_ARKIT)]
    return FusedFrame(seq, time.time(), time.monotonic(), v, np.ones(channels.N_CHANNELS, bool),
                      dict.fromkeys(channels.REGION_NAMES), {"conformance": 1.0})


def check_sink(cls: type, options: Any, receiver: Receiver, frames: int = 5, timeout: float = 10.0) -> None:
    """The contract every Sink adapter keeps, checked at a real receiver.

    ``options`` must point the sink at ``receiver``.  open/close are idempotent; a send
    before open is ignored; after a first frame has arrived (a SUB needs a moment to
    join), ``frames`` frames with distinct weights are sent and must ALL arrive and
    decode to the weights sent (float32), and be counted as ``frames`` with no drops or
    errors; ``send_status`` never raises.  A sink that raises, drops, or sends nothing
    or something else fails.
    """
    from faced import channels
    from faced.sinks.base import Sink

    _need_asserts()
    assert issubclass(cls, Sink), f"{cls} is not a Sink"
    sink = cls("conformance", options)
    sink.send(_frame(0, 0))  # not open: ignored
    assert sink.health()["counters"].get("frames", 0) == 0, "a send before open was counted"
    sink.open()
    sink.open()
    try:
        sent, deadline = 0, time.monotonic() + timeout
        while True:  # until the receiver has joined
            sent += 1
            sink.send(_frame(sent, 0))
            if receiver.frames(0.1) or time.monotonic() > deadline:
                break
        c = sink.health()["counters"]
        assert sent and c["frames"] == sent, f"{sent} sent, counters {c}; health {sink.health()}"
        want = {}  # what each frame must decode to, taken before the sink sees the frame
        for k in range(1, frames + 1):
            fr = _frame(sent + k, k)
            want[k] = dict(zip(channels.ARKIT_NAMES, fr.values[:channels.N_ARKIT].tolist()))
            sink.send(fr)
        got: list[dict[str, float]] = []
        while len(got) < frames:
            more = receiver.frames(timeout)
            if not more:
                break
            got += more
        assert len(got) == frames, f"{len(got)} of {frames} frames arrived; health {sink.health()}"
        for (k, expect), received in zip(want.items(), got):
            wrong = {n: (expect.get(n), received.get(n)) for n in set(expect) | set(received)
                     if expect.get(n) != received.get(n)}
            assert not wrong, f"frame {k} did not decode to what was sent: {{name: (sent, got)}} {wrong}"
        c = sink.health()["counters"]
        assert c["frames"] == sent + frames and c["dropped"] == 0 and c["errors"] == 0, c
        sink.send_status({"t": time.time()})
        assert sink.health()["open"] is True
    finally:
        sink.close()
    sink.close()
    assert sink.health()["open"] is False
