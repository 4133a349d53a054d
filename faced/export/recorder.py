"""Record a running daemon's frames to a take file (the ZeroMQ adapter of ``faced record``).

Consumes ``frame`` messages from the daemon's PUB endpoint; emits JSON lines (see
:mod:`faced.export.take`): a header, then ``{"recv": unix s, "frame": {...}}`` per frame.
Undecodable messages are counted and skipped.  Lines are flushed at least every 0.5 s, so
a recording cut short (killed, disk full) loses at most its last partial line.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from typing import TextIO

import zmq

from faced._version import PROTOCOL_VERSION, __version__
from faced.errors import ProtocolError
from faced.export.take import header
from faced.wire import frames as wire


@dataclass
class RecordResult:
    frames: int = 0
    bad: int = 0
    gaps: int = 0          # frames the daemon published that this subscriber did not get
    first_t: float | None = None
    first_recv: float = 0.0
    last_t: float | None = None

    @property
    def seconds(self) -> float:
        return 0.0 if self.first_t is None else float(self.last_t - self.first_t)


def record(out: TextIO, endpoint: str, seconds: float | None = None, max_frames: int | None = None,
           wait_first: float | None = None, should_stop=lambda: False, on_wait=None) -> RecordResult:
    """Record until ``seconds`` after the first frame, ``max_frames``, or ``should_stop()``.

    ``wait_first``: give up (return with 0 frames) if no frame came within this many
    seconds; ``on_wait(elapsed)`` is called about every 2 s while waiting for the first.
    """
    res = RecordResult()
    sock = zmq.Context.instance().socket(zmq.SUB)
    sock.setsockopt(zmq.RCVHWM, 10000)
    sock.setsockopt(zmq.LINGER, 0)
    sock.setsockopt(zmq.SUBSCRIBE, wire.TOPIC_FRAME)
    sock.connect(endpoint)
    started = time.time()
    out.write(json.dumps(header(endpoint, started, __version__, PROTOCOL_VERSION)) + "\n")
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
            out.write(json.dumps({"recv": recv, "frame": body}, separators=(",", ":"), default=float) + "\n")
            if time.monotonic() - last_flush > 0.5:
                out.flush()
                last_flush = time.monotonic()
    finally:
        out.flush()
        sock.close(0)
    return res
