"""The capture thread: :class:`LatestFrameGrabber` runs a frame input on its own thread
and keeps only the newest frame.

Consumes an input factory (a fresh :class:`faced.devices.frames.FrameInput` per
(re)open); emits frames to one consumer through :meth:`LatestFrameGrabber.latest` and
:meth:`LatestFrameGrabber.wait`.  Older unread frames are dropped and counted; a missing
or vanished device is retried with exponential backoff; states are reported through a
callback.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from faced.devices.frames import Frame, FrameInput, FrameInputError

__all__ = ["GrabberStats", "LatestFrameGrabber", "StateCallback"]

StateCallback = Callable[[str, str], None]


@dataclass
class GrabberStats:
    """Counters of a :class:`LatestFrameGrabber` (read under its lock)."""

    frames: int = 0          # frames captured
    dropped: int = 0         # frames replaced before anyone took them
    errors: int = 0          # failed opens and reads (each retried)
    bad_frames: int = 0      # frames that could not be decoded (skipped)
    reconnects: int = 0      # successful opens after the first
    loops: int = 0           # passes over a looping file
    fps: float = 0.0         # measured capture rate (exponential average)
    extra: dict = field(default_factory=dict)


class LatestFrameGrabber:
    """Runs a :class:`FrameInput` on its own thread and keeps only the newest frame.

    ``factory()`` builds a fresh input for each (re)open.  States reported through
    ``on_state(state, message)``: ``"opening"``, ``"ok"``, ``"waiting"`` (missing or
    vanished; retried after ``retry_min_s`` doubling up to ``retry_max_s``), ``"ended"``
    (a file or folder reached its end and ``loop`` is off).

    ``realtime``: for files and folders, deliver frames at the input's own frame rate
    (as a camera would) instead of as fast as they decode; ``speed`` scales that rate.
    Consumers call :meth:`latest` (never blocks) or :meth:`wait` (blocks up to a timeout
    for a frame newer than the one they had).  ``drop=False`` (for files: process every
    frame) makes the capture thread wait until the consumer took the previous frame
    instead of replacing it; never use it with a live camera.
    """

    def __init__(self, factory: Callable[[], FrameInput], *, loop: bool = False,
                 realtime: bool = True, speed: float = 1.0, retry_min_s: float = 0.5,
                 retry_max_s: float = 8.0, on_state: StateCallback | None = None,
                 name: str = "capture", drop: bool = True) -> None:
        self._factory = factory
        self.drop = drop
        self.loop = loop
        self.realtime = realtime
        self.speed = speed
        self.retry_min_s, self.retry_max_s = retry_min_s, retry_max_s
        self._on_state = on_state or (lambda state, message: None)
        self._cond = threading.Condition()
        self._frame: Frame | None = None
        self._taken = True
        self._seq = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.stats = GrabberStats()
        self.state = "stopped"
        self.message = ""
        self.input_info: dict[str, Any] = {}
        self._name = name

    # ---- control --------------------------------------------------------------------------
    def start(self) -> None:
        """Start the capture thread (once; a stopped grabber stays stopped)."""
        with self._cond:
            if self._thread is not None or self._stop.is_set():
                return
            self._thread = threading.Thread(target=self._run, name=self._name, daemon=True)
            self._thread.start()

    def stop(self, timeout: float = 5.0) -> None:
        """Stop and join the capture thread (the input is closed by it).  Idempotent."""
        with self._cond:
            self._stop.set()
            self._cond.notify_all()
            thread, self._thread = self._thread, None
        if thread is not None:
            thread.join(timeout)

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    # ---- consumers --------------------------------------------------------------------------
    def latest(self) -> tuple[int, Frame | None]:
        """(sequence number, newest frame or None); never blocks."""
        with self._cond:
            self._taken = True
            return self._seq, self._frame

    def wait(self, after_seq: int, timeout: float) -> tuple[int, Frame | None]:
        """Block until a frame newer than ``after_seq`` exists (or ``timeout`` passes, or
        the grabber ends); returns (sequence, frame) - the frame is None on time-out."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while self._seq <= after_seq and not self._stop.is_set() and self.state != "ended":
                left = deadline - time.monotonic()
                if left <= 0:
                    return self._seq, None
                self._cond.wait(left)
            if self._seq <= after_seq:
                return self._seq, None
            self._taken = True
            return self._seq, self._frame

    # ---- the thread -------------------------------------------------------------------------
    def _set_state(self, state: str, message: str = "") -> None:
        changed = (state, message) != (self.state, self.message)
        with self._cond:
            self.state, self.message = state, message
            self._cond.notify_all()
        if changed:
            self._on_state(state, message)

    @property
    def _retry_note(self) -> str:
        if self.retry_min_s >= self.retry_max_s:   # no backoff: one delay ('every 30-30 s' read oddly)
            return f"retrying every {self.retry_min_s:g} s"
        return f"retrying every {self.retry_min_s:g}-{self.retry_max_s:g} s"

    def _publish(self, frame: Frame) -> None:
        with self._cond:
            if not self.drop:       # lossless: wait until the consumer took the last frame
                while not self._taken and not self._stop.is_set():
                    self._cond.wait(0.1)
            if not self._taken:
                self.stats.dropped += 1
            self._frame, self._taken = frame, False
            self._seq += 1
            self.stats.frames += 1
            self._cond.notify_all()

    def _run(self) -> None:
        delay = self.retry_min_s
        opened_once = False
        while not self._stop.is_set():
            if self.state not in ("waiting",):
                self._set_state("opening", "")
            try:
                source = self._factory()
                source.open()
            except FrameInputError as err:
                self.stats.errors += 1
                self._set_state("waiting", f"{err}; {self._retry_note}")
                if self._stop.wait(delay):
                    break
                delay = min(self.retry_max_s, delay * 2)
                continue
            except Exception as err:  # noqa: BLE001 - any open failure is retried, not fatal
                self.stats.errors += 1
                self._set_state("waiting", f"{type(err).__name__}: {err}; {self._retry_note}")
                if self._stop.wait(delay):
                    break
                delay = min(self.retry_max_s, delay * 2)
                continue
            if opened_once:
                self.stats.reconnects += 1
            opened_once = True
            self.input_info = source.info()
            self._set_state("ok", source.description)
            try:
                outcome = self._pump(source)
            finally:
                source.close()
            if outcome == "vanished":
                self.stats.errors += 1
                if self._stop.wait(delay):
                    break
                delay = min(self.retry_max_s, delay * 2)
                continue
            delay = self.retry_min_s
            if outcome == "ended":
                if self.loop and not self._stop.is_set():
                    self.stats.loops += 1
                    continue
                break
        if self.state != "ended":
            self._set_state("stopped", "")

    def _pump(self, source: FrameInput) -> str:
        """Read frames until the input ends ("ended"), fails ("vanished") or we stop."""
        pace = (not source.live) and self.realtime and source.fps > 0
        period = 1.0 / (source.fps * self.speed) if pace else 0.0
        next_due = time.monotonic()
        last_t = None
        bad_run = 0
        while not self._stop.is_set():
            try:
                frame = source.read()
            except FrameInputError as err:
                if source.live:
                    self._set_state("waiting", f"{err}; {self._retry_note}")
                    return "vanished"
                self.stats.bad_frames += 1
                bad_run += 1
                if bad_run > 30:
                    self._set_state("waiting", f"{err} (30 bad frames in a row)")
                    return "vanished"
                continue
            bad_run = 0
            if frame is None:
                truncated = getattr(source, "truncated", False)
                read = getattr(source, "frames_read", None)
                expected = source.info().get("frames")
                if truncated:
                    self.stats.extra["truncated"] = (f"{source.description} ended after {read} of "
                                                     f"{expected} frames (truncated?)")
                if not self.loop:
                    note = self.stats.extra.get("truncated", "")
                    self._set_state("ended", f"{source.description} ended"
                                    + (f": {note}" if note else ""))
                return "ended"
            if pace:
                now = time.monotonic()
                if next_due > now:
                    if self._stop.wait(next_due - now):
                        return "stopped"
                next_due = max(next_due + period, time.monotonic() - period)
                frame = Frame(frame.image, frame.index, frame.pts, time.monotonic(),
                              self.stats.loops)
            elif self.stats.loops:
                frame = Frame(frame.image, frame.index, frame.pts, frame.t, self.stats.loops)
            if last_t is not None and frame.t > last_t:
                inst = 1.0 / (frame.t - last_t)
                self.stats.fps = inst if self.stats.fps == 0 else 0.9 * self.stats.fps + 0.1 * inst
            last_t = frame.t
            self._publish(frame)
        return "stopped"
