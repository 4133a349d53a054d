"""Run a source in its own process (layer key ``isolate = true``).

Consumes a Source class and its options; emits, in the daemon, the samples the source
pushes in a child process.  Why: a face tracker's C code (dlib, MediaPipe) holds the GIL
for milliseconds per frame and for seconds while its model loads, which would delay
ticks; in its own process it also gets the second core, and a crash in native code
(a segfault in a camera driver or a model) takes down only the child, which is restarted
with backoff while the daemon keeps publishing (the layer fades out meanwhile).

The child builds the real source with the same options, starts it, and sends every
sample it pushes, and its health every 0.25 s, over a pipe: a sample as one packed bytes
message (:class:`SamplePacker`: raw arrays and ``extra``'s numbers in a layout sent once;
a sample that does not fit goes pickled), everything else pickled.  Control commands go the
other way and get one reply each; the child's ``context.request`` (a gamepad button
asking for ``calibrate``) is answered by the daemon.  Timestamps are CLOCK_MONOTONIC,
which is system-wide, so the child's sample times compare with the tick's.

Only sources that push samples from their own threads (the webcam) make sense here; a
source that computes samples in ``_sample_at`` (idle) runs in the daemon.
"""

from __future__ import annotations

import array
import importlib
import itertools
import logging
import multiprocessing
import multiprocessing.connection
import os
import pickle
import signal
import struct
import threading
import time
from typing import Any

import numpy as np

from faced.core.frame import Sample
from faced.errors import ControlError
from faced.sources.base import Source, SourceContext

log = logging.getLogger("faced.isolated")

_HEALTH_INTERVAL_S = 0.25
_REPLY_TIMEOUT_S = 10.0
#: a child that lived this long before it died is restarted after the first delay again;
#: one that keeps dying sooner waits twice as long each time (up to restart_max_s)
_STABLE_S = 10.0

#: first byte of a packed sample message; a pickled message starts with pickle's 0x80
_TAG = b"S"
_HEAD = struct.Struct("<cIdd")     # tag, layout number, t, confidence


class SamplePacker:
    """A sample as one bytes message: a 24-byte header, the values and the mask as raw
    arrays, and ``extra``'s numbers as one float64 array in a layout sent once.

    ``extra`` must be flat bools, ints and floats plus dicts of floats (the webcam's:
    face, calibrated, frame, capture_mono, aus, mouth_visible); the layout (the keys,
    each value's kind, the array length) goes over once as a pickled ``("layout", n,
    layout)`` message whenever it changes.  A sample that does not fit (a ``note``
    string, other dtypes) returns None from :meth:`pack` and is sent pickled as before.
    float64 holds bools, ints below 2**53 and floats exactly, so the daemon gets the
    very values the child pushed (:class:`SampleUnpacker`)."""

    def __init__(self) -> None:
        self._keys: tuple = ()
        self._sub: tuple = ()
        self._kinds: tuple = ()
        self._n = 0
        self._size = -1
        self.layout: tuple | None = None     # set when a new layout must be sent first

    def pack(self, s: Sample) -> bytes | None:
        v, m, extra = s.values, s.mask, s.extra
        if v.dtype != np.float64 or m.dtype != np.bool_ or v.ndim != 1 or m.shape != v.shape:
            return None
        kinds: list = []
        nums: list = []
        for x in extra.values():
            kind = type(x)
            if kind is float or kind is bool:
                kinds.append(kind)
                nums.append(x)
            elif kind is dict:
                vals = list(x.values())
                for y in vals:
                    if type(y) is not float:
                        return None
                kinds.append(tuple(x))
                nums.extend(vals)
            elif kind is int and -2**53 < x < 2**53:
                kinds.append(int)
                nums.append(x)
            else:
                return None
        keys = tuple(extra)
        kinds_t = tuple(kinds)
        if keys != self._keys or kinds_t != self._kinds or v.shape[0] != self._size:
            self._keys, self._kinds, self._size = keys, kinds_t, v.shape[0]
            self._n += 1
            self.layout = (self._n, v.shape[0], tuple(
                (k, kd if isinstance(kd, tuple) else kd.__name__) for k, kd in zip(keys, kinds_t)))
        return b"".join((_HEAD.pack(_TAG, self._n, s.t, s.confidence), v.tobytes(), m.tobytes(),
                         array.array("d", nums).tobytes()))


class SampleUnpacker:
    """The daemon's side of :class:`SamplePacker`."""

    def __init__(self) -> None:
        self._n = -1
        self._size = 0
        self._fields: tuple = ()
        self._width = 0

    def set_layout(self, n: int, size: int, fields: tuple) -> None:
        self._n, self._size, self._fields = n, size, fields
        self._width = sum(len(k) if isinstance(k, tuple) else 1 for _, k in fields)

    def unpack(self, data: bytes) -> Sample:
        _, n, t, conf = _HEAD.unpack_from(data)
        if n != self._n:
            raise ValueError(f"packed sample with layout {n}, but layout {self._n} was announced")
        off, size = _HEAD.size, self._size
        values = np.frombuffer(data, np.float64, size, off).copy()
        mask = np.frombuffer(data, np.bool_, size, off + 8 * size).copy()
        nums = array.array("d", data[off + 9 * size:])
        if len(nums) != self._width:
            raise ValueError(f"packed sample with {len(nums)} extra numbers, the layout has {self._width}")
        extra: dict[str, Any] = {}
        i = 0
        for k, kind in self._fields:
            if isinstance(kind, tuple):
                extra[k] = dict(zip(kind, nums[i:i + len(kind)]))
                i += len(kind)
            else:
                x = nums[i]
                extra[k] = x if kind == "float" else bool(x) if kind == "bool" else int(x)
                i += 1
        return Sample(values, mask, t, conf, extra)


def _child_main(module: str, qualname: str, name: str, options: Any, conn, log_level: int,
                journal: bool) -> None:  # pragma: no cover - runs in the child process
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C reaches the daemon, which stops us
    from faced.runtime.service import setup_logging

    setup_logging(logging.getLevelName(log_level).lower(), "journal" if journal else "plain")
    cls = getattr(importlib.import_module(module), qualname)
    send_lock = threading.Lock()
    waiting: dict[int, list] = {}
    ids = itertools.count(1)

    def send(msg: tuple) -> None:
        with send_lock:
            conn.send(msg)

    def request(cmd: str, args: dict) -> dict:
        rid = next(ids)
        done = threading.Event()
        slot: list[Any] = [done, None]
        waiting[rid] = slot
        send(("request", rid, cmd, args))
        if not done.wait(_REPLY_TIMEOUT_S):
            waiting.pop(rid, None)
            return {"ok": False, "error": f"no reply from the daemon to {cmd!r}"}
        reply: dict[str, Any] = slot[1]
        return reply

    src = cls(name, options, SourceContext(request=request, isolated=True))
    base_push = src._push
    packer = SamplePacker()

    def push(sample: Sample) -> None:
        base_push(sample)
        data = packer.pack(sample)
        if data is None:
            send(("sample", sample.values, sample.mask, sample.t, sample.confidence, sample.extra))
            return
        with send_lock:
            if packer.layout is not None:
                conn.send(("layout", *packer.layout))
                packer.layout = None
            conn.send_bytes(data)

    src._push = push  # type: ignore[method-assign,unused-ignore]
    src.start()
    next_health = 0.0
    try:
        while True:
            now = time.monotonic()
            if now >= next_health:
                next_health = now + _HEALTH_INTERVAL_S
                send(("health", src.health()))
            if not conn.poll(_HEALTH_INTERVAL_S):
                continue
            msg = conn.recv()
            if msg[0] == "stop":
                break
            if msg[0] == "cmd":
                _, rid, cmd, args = msg
                try:
                    send(("reply", rid, True, src.command(cmd, args)))
                except Exception as err:  # noqa: BLE001 - the reply says why
                    send(("reply", rid, False, f"{type(err).__name__}: {err}" if not isinstance(err, ControlError)
                          else str(err)))
            elif msg[0] == "reply":
                slot = waiting.pop(msg[1], None)
                if slot is not None:
                    slot[1] = msg[2]
                    slot[0].set()
    except (EOFError, OSError, KeyboardInterrupt):
        pass  # the daemon went away
    finally:
        src.stop()
        try:
            send(("health", src.health()))
        except (OSError, EOFError):
            pass


class IsolatedSource(Source):
    """A Source whose real implementation runs in a child process (see the module doc)."""

    def __init__(self, cls: type[Source], name: str, options: Any = None,
                 context: SourceContext | None = None, restart_max_s: float = 30.0) -> None:
        super().__init__(name, options if options is not None else cls.Options(), context)
        self.kind = cls.kind  # type: ignore[misc]  # requests are routed by kind
        self.COMMANDS = cls.COMMANDS  # type: ignore[misc]  # and the child's commands
        self._cls = cls
        self._restart_max_s = restart_max_s
        self._proc: multiprocessing.process.BaseProcess | None = None
        self._conn: Any = None
        self._reader: threading.Thread | None = None
        self._stopping = threading.Event()
        self._send_lock = threading.Lock()
        self._replies: dict[int, list] = {}
        self._ids = itertools.count(1)
        self._child_health: dict[str, Any] | None = None
        self._restarts = 0
        self._exit_codes: list[int | None] = []
        self._spawned_at = 0.0
        self._backoff_s = 0.0
        self._restart_at: float | None = None
        # multiprocessing's poll calls waitpid on the child: two threads polling one child
        # race, and the loser gets ECHILD and reads its exit code as None (CI saw this with
        # the status map asking is_alive() while the reader waited for the code). One
        # thread at a time asks.
        self._reap_lock = threading.Lock()
        self._child_logged_stop = False

    # ---- lifecycle --------------------------------------------------------------------
    def _spawn(self) -> None:
        ctx = multiprocessing.get_context("spawn")
        parent, child = ctx.Pipe(duplex=True)
        root = logging.getLogger("faced")
        journal = any(type(h.formatter).__name__ == "JournalFormatter" for h in root.handlers)
        proc = ctx.Process(target=_child_main, name=f"faced-{self.name}",
                           args=(self._cls.__module__, self._cls.__qualname__, self.name, self.options,
                                 child, root.getEffectiveLevel(), journal), daemon=True)
        proc.start()
        child.close()
        self._proc, self._conn = proc, parent
        self._spawned_at = time.monotonic()

    def _open(self) -> None:
        self._stopping.clear()
        self._set_state("waiting", "starting its process")
        self._spawn()
        self._reader = threading.Thread(target=self._read, name=f"{self.name}-isolated", daemon=True)
        self._reader.start()

    def _close(self) -> None:
        self._stopping.set()
        proc, conn = self._proc, self._conn
        if conn is not None:
            try:
                self._send(("stop",))
            except (OSError, ValueError):
                pass
        if proc is not None:
            # a process that ends by itself (exit 0) stopped its source, which logged 'stopped'
            self._child_logged_stop = self._wait_exit(proc, 10.0) == 0
            if self._alive(proc):
                proc.terminate()
                self._wait_exit(proc, 3.0)
            if self._alive(proc):
                proc.kill()
                self._wait_exit(proc, 3.0)
        if self._reader is not None:
            self._reader.join(5.0)
            self._reader = None
        if conn is not None:
            conn.close()
        self._proc = self._conn = None

    def stop(self) -> None:
        """As every source's, but 'stopped' is logged only when its process did not log it."""
        if not self._started:
            return
        self._started = False
        self._child_logged_stop = False
        try:
            self._close()
        finally:
            self._set_state("stopped", log_change=not self._child_logged_stop)

    def _alive(self, proc: multiprocessing.process.BaseProcess) -> bool:
        with self._reap_lock:
            return proc.is_alive()

    def _wait_exit(self, proc: multiprocessing.process.BaseProcess, timeout: float) -> int | None:
        """Wait up to ``timeout`` s for ``proc`` to end; its exit code, or None if it runs on.
        The wait for the end is outside the lock (the status map stays answerable); only the
        reaping is inside it."""
        ended = bool(multiprocessing.connection.wait([proc.sentinel], timeout))
        with self._reap_lock:
            if ended:
                proc.join()  # its end is signalled: the reaping waitpid returns at once
            return proc.exitcode

    def _send(self, msg: tuple) -> None:
        with self._send_lock:
            assert self._conn is not None
            self._conn.send(msg)

    # ---- the reader thread: samples, health, replies, restarts ---------------------------
    def _read(self) -> None:
        backoff = 1.0
        unpacker = SampleUnpacker()
        while not self._stopping.is_set():
            conn = self._conn
            try:
                data = conn.recv_bytes()
            except (EOFError, OSError):
                if self._stopping.is_set():
                    return
                proc = self._proc
                # The pipe closes as the child dies: wait for its end and read its code
                # (under the reap lock, so a status request cannot steal it).
                code = self._wait_exit(proc, 30.0) if proc is not None else None
                self._exit_codes.append(code)
                self.count("process_exits")
                why = f"its process exited with code {code}" + (
                    f" (signal {-code})" if isinstance(code, int) and code < 0 else "")
                self._fail_pending(why)
                if time.monotonic() - self._spawned_at >= _STABLE_S:
                    backoff = 1.0
                self._backoff_s = backoff
                self._restart_at = time.monotonic() + backoff
                self._set_state("error", f"{why}; restart {self._restarts + 1} in {backoff:g} s (the delay "
                                f"doubles, up to {self._restart_max_s:g} s, while it dies within {_STABLE_S:g} s)")
                if self._stopping.wait(backoff):
                    return
                backoff = min(self._restart_max_s, backoff * 2)
                self._restart_at = None
                self._restarts += 1
                try:
                    conn.close()
                    self._spawn()
                except OSError as err:
                    self._set_state("error", f"cannot start its process: {err}")
                unpacker = SampleUnpacker()
                continue
            if data[:1] == _TAG:
                try:
                    self._push(unpacker.unpack(data))
                except (ValueError, struct.error) as err:
                    self.count("bad_messages")
                    log.warning("source %s: a bad sample message from its process: %s", self.name, err)
                continue
            msg = pickle.loads(data)
            kind = msg[0]
            if kind == "layout":
                unpacker.set_layout(*msg[1:])
            elif kind == "sample":
                _, values, mask, t, conf, extra = msg
                self._push(Sample(values, mask, t, conf, extra))
            elif kind == "health":
                self._child_health = msg[1]
                st = msg[1].get("state", "ok")
                if st != "stopped":   # the child's process has logged the change already
                    self._set_state(st, msg[1].get("message", ""), log_change=False)
            elif kind == "reply":
                slot = self._replies.pop(msg[1], None)
                if slot is not None:
                    slot[1], slot[2] = msg[2], msg[3]
                    slot[0].set()
            elif kind == "request":
                _, rid, cmd, args = msg
                threading.Thread(target=self._answer, args=(rid, cmd, args), daemon=True).start()

    def _answer(self, rid: int, cmd: str, args: dict) -> None:
        reply = self.context.request(cmd, args)
        try:
            self._send(("reply", rid, reply))
        except (OSError, ValueError, AssertionError):
            pass

    def _fail_pending(self, why: str) -> None:
        for rid, slot in list(self._replies.items()):
            slot[1], slot[2] = False, why
            slot[0].set()
            self._replies.pop(rid, None)

    # ---- public overrides -----------------------------------------------------------------
    def _command(self, name: str, args: dict[str, Any]) -> Any:
        if self._conn is None:
            raise ControlError(f"source {self.name!r} is not running")
        rid = next(self._ids)
        slot: list = [threading.Event(), False, None]
        self._replies[rid] = slot
        try:
            self._send(("cmd", rid, name, args))
        except (OSError, ValueError) as err:
            self._replies.pop(rid, None)
            raise ControlError(f"source {self.name!r}: its process is not reachable: {err}") from err
        if not slot[0].wait(_REPLY_TIMEOUT_S):
            self._replies.pop(rid, None)
            raise ControlError(f"source {self.name!r}: no reply from its process within {_REPLY_TIMEOUT_S:g} s")
        if not slot[1]:
            raise ControlError(str(slot[2]))
        return slot[2]

    def health(self) -> dict[str, Any]:
        own = super().health()
        child = dict(self._child_health or {})
        child.pop("state", None)
        child.pop("message", None)
        counters = {**child.pop("counters", {}), **own["counters"]}
        proc = self._proc
        return {**child, "kind": self.kind, "state": own["state"], "message": own["message"],
                "counters": counters,
                "process": {"pid": proc.pid if proc is not None else None,
                            "alive": bool(proc is not None and self._alive(proc)),
                            "restarts": self._restarts, "exit_codes": self._exit_codes[-5:],
                            "backoff_s": self._backoff_s,
                            "restart_in_s": None if self._restart_at is None
                            else max(0.0, self._restart_at - time.monotonic()),
                            "daemon_pid": os.getpid()}}


__all__ = ["IsolatedSource", "SamplePacker", "SampleUnpacker"]
