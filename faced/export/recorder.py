"""Record a running daemon's frames to a take file (the ZeroMQ adapter of ``faced record``).

Consumes ``frame`` messages from the daemon's PUB endpoint; emits JSON lines (see
:mod:`faced.export.take`): a header, then ``{"recv": unix s, "frame": {...}}`` per frame.
Undecodable messages are counted and skipped.  Whole lines are written at least every
0.5 s straight to the file descriptor (no library buffer that could hold half a line).
A write that fails (disk full, file size limit, I/O error) ends the recording: the file
is cut back to its last complete line, so the take so far stays readable, and
``RecordResult.error`` says what happened.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TextIO

import zmq

from faced._version import PROTOCOL_VERSION, __version__
from faced.errors import ProtocolError
from faced.export.take import header
from faced.runtime.binds import ipv6
from faced.runtime.curve import ClientKeys
from faced.runtime.curve import connect as curve_connect
from faced.wire import frames as wire

__all__ = ["record", "RecordResult"]


@dataclass
class RecordResult:
    frames: int = 0
    bad: int = 0
    gaps: int = 0          # frames the daemon published that this subscriber did not get
    first_t: float | None = None
    first_recv: float = 0.0
    last_t: float | None = None
    error: str | None = None   # why the recording stopped early (a write failed)
    kept_bytes: int = 0        # the file's length: whole lines only

    @property
    def seconds(self) -> float:
        return 0.0 if self.first_t is None or self.last_t is None else float(self.last_t - self.first_t)


def record(out: TextIO, endpoint: str, seconds: float | None = None, max_frames: int | None = None,
           wait_first: float | None = None, should_stop: Callable[[], bool] = lambda: False,
           on_wait: Callable[[float], None] | None = None,
           curve: ClientKeys | None = None) -> RecordResult:
    """Record until ``seconds`` after the first frame, ``max_frames``, or ``should_stop()``.

    ``wait_first``: give up (return with 0 frames) if no frame came within this many
    seconds; ``on_wait(elapsed)`` is called about every 2 s while waiting for the first.
    """
    res = RecordResult()
    sock: zmq.Socket[bytes] = zmq.Context.instance().socket(zmq.SUB)
    sock.setsockopt(zmq.RCVHWM, 10000)
    sock.setsockopt(zmq.LINGER, 0)
    sock.setsockopt(zmq.IPV6, ipv6(endpoint))
    sock.setsockopt(zmq.SUBSCRIBE, wire.TOPIC_FRAME)
    curve_connect(sock, curve)
    sock.connect(endpoint)
    started = time.time()
    out.write(json.dumps(header(endpoint, started, __version__, PROTOCOL_VERSION)) + "\n")
    out.flush()
    writer = _LineWriter(out, res)
    last_flush = time.monotonic()
    waited_since = time.monotonic()
    last_seq = None
    try:
        while not should_stop():
            if res.frames and seconds is not None and time.time() - res.first_recv >= seconds:
                break
            if max_frames is not None and res.frames >= max_frames:
                break
            if not sock.poll(200):
                if not res.frames:
                    elapsed = time.monotonic() - waited_since
                    if wait_first is not None and elapsed >= wait_first:
                        break
                    if on_wait is not None and int(elapsed * 5) % 10 == 0:
                        on_wait(elapsed)
                continue
            parts = sock.recv_multipart()
            recv = time.time()
            try:
                topic, body = wire.decode(parts)
            except ProtocolError:
                res.bad += 1
                continue
            if topic != "frame" or not isinstance(body.get("weights"), dict):
                res.bad += topic == "frame"
                continue
            seq = body.get("seq")
            if isinstance(seq, int) and last_seq is not None and seq > last_seq + 1:
                res.gaps += seq - last_seq - 1
            last_seq = seq if isinstance(seq, int) else last_seq
            if not res.frames:
                res.first_recv = recv
                res.first_t = float(body.get("t", recv))
            res.last_t = float(body.get("t", recv))
            res.frames += 1
            writer.add(json.dumps({"recv": recv, "frame": body}, separators=(",", ":"), default=float) + "\n")
            if time.monotonic() - last_flush > 0.5:
                last_flush = time.monotonic()
                if not writer.flush():
                    break
    finally:
        writer.flush()
        sock.close(0)
    return res


class _LineWriter:
    """Whole lines to the file descriptor behind ``out``; on a failed write the file is
    cut back to the end of its last complete line and the error is kept in ``res``."""

    def __init__(self, out: TextIO, res: RecordResult) -> None:
        self.fd = out.fileno()
        self.res = res
        self.pending: list[str] = []
        self.good = os.lseek(self.fd, 0, os.SEEK_CUR)
        res.kept_bytes = self.good

    def add(self, line: str) -> None:
        self.pending.append(line)

    def flush(self) -> bool:
        if self.res.error is not None or not self.pending:
            return self.res.error is None
        data = "".join(self.pending).encode("utf-8")
        self.pending.clear()
        done = 0
        try:
            while done < len(data):
                done += os.write(self.fd, data[done:])
        except OSError as err:
            whole = data[:done].rfind(b"\n") + 1
            lost = data[whole:].count(b"\n")
            self.res.frames -= lost
            self.good += whole
            try:
                os.ftruncate(self.fd, self.good)
            except OSError:
                pass
            self.res.error = (f"writing the take failed after {self.good} bytes: {err.strerror or err}"
                              f" (errno {err.errno}); the last {lost} frame(s) are not in the file")
            self.res.kept_bytes = self.good
            return False
        self.good += done
        self.res.kept_bytes = self.good
        return True
