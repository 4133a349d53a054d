"""The tick loop: publishes frames on fresh data and on a drift-free fixed schedule.

Fixed tick ``k`` is due at ``t0 + k / rate``; the loop sleeps until then, so errors never
accumulate.  If it falls more than one period behind (a stalled machine), the missed
ticks are counted and the schedule jumps ahead instead of bursting.

With ``publish = "on_data"`` (the default) the loop also wakes when a source signals a
fresh sample (``fresh`` event: a webcam frame, an audio block, a VMC packet, a gamepad
report) and publishes at once, so a capture does not wait for the next tick.  Frames
published on data are at least ``1 / max_rate_hz`` apart: data that comes sooner is
coalesced into one frame at the earliest allowed time, so a flooding source cannot raise
the output rate above the cap or starve anything.  A fixed tick that a data frame has
covered is skipped (counted as ``merged``) and the fixed schedule restarts one period
(``1 / rate_hz``, or ``1 / max_rate_hz`` when that is longer) after the data frame: the
fixed tick is a floor that fires when no frame has gone out for a period, not extra
frames on top of the data.  A 30 fps webcam at 60 Hz gives 60 evenly spread frames/s
(not 90; and not 30 either, which a skip rule kept on the old phase gave whenever the
ticks fell just under a period after the data frames).  While data streams in (data
frames less than 4 periods apart), the fixed tick due when the next data frame is expected
(by the data frames' usual spacing, within a quarter of a period) waits up to a quarter of
a period for it, and the data frame takes its place: a 30 Hz source's frames land just
after that tick's time about as often as just before, and each such frame went out a
moment after the fixed one (66-69 frames/s measured, some under 5 ms apart).  The other
fixed ticks keep their time, so a 30 Hz source at 60 Hz still gets its fixed frames
midway.  A fixed tick never delays a data frame (a webcam frame that lands just after a
fixed tick goes out at once instead of waiting up to ``1 / max_rate_hz``).  So no two
frames are further apart than about 1.25 periods (plus the tick's lateness), the output is
at most ``max_rate_hz`` frames per second, and under a flood every fixed tick is merged.  The fixed tick carries what
has no fresh data (idle motion, fades): with only such sources the output is exactly
``rate_hz``.

A source signals through :meth:`TickLoop.notify` (the engine's ``on_fresh``).  When the
cap allows a frame at once and no publish is under way, the frame is published right
there, on the notifying thread (the webcam's pipe reader, the audio thread, the OSC
input...): no hand-off to the tick thread and no wake-up in between.  Otherwise
``fresh`` is set and the tick thread publishes it as soon as the cap allows.  One lock
keeps to one publish at a time, whichever thread runs it; a sample that is set while
one runs goes out with it or right after it.

The loop owns its :class:`LoopStats` (lateness of fixed ticks, durations, missed,
merged); status reads them.  Consumes a ``tick(now)`` callable; emits nothing else.

Test seam: when the environment variable ``FACED_DEBUG_STALL_FILE`` names a path, the
tick thread stalls while holding the publishing lock (no tick runs on any thread, no
watchdog ping is sent) for as long as that file exists, as a tick that hangs would; the
other threads go on.  Read when the loop is built; unset, it costs nothing.
tests/runtime/test_claims_watchdog.py uses it.
"""

from __future__ import annotations

import logging
import os
import threading
import time
from collections.abc import Callable
from typing import Any

from faced.runtime.stats import LoopStats

log = logging.getLogger("faced.loop")

STALL_ENV = "FACED_DEBUG_STALL_FILE"
#: a fixed tick due when the next data frame is expected waits up to this share of a period
#: for it; data streams in while data frames come less than _STREAM periods apart
_GRACE = 0.25
_STREAM = 4.0


class TickLoop:
    def __init__(self, tick: Callable[[float], Any], rate_hz: float, clock: Callable[[], float] = time.monotonic,
                 on_tick: Callable[[float], None] | None = None, stats: LoopStats | None = None,
                 fresh: threading.Event | None = None, publish: str = "fixed", max_rate_hz: float = 240.0,
                 on_error: Callable[[], None] | None = None) -> None:
        self.tick = tick
        self.clock = clock
        self.period = 1.0 / rate_hz
        self.on_tick = on_tick
        self.on_error = on_error
        self.stats = stats or LoopStats(int(rate_hz * 60))
        self.fresh = fresh or threading.Event()
        self.on_data = publish == "on_data"
        self.min_gap = 1.0 / max_rate_hz
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._change: tuple[float, str, float] | None = None
        self._last_data_pub = float("-inf")
        self._data_gap: float | None = None    # the data frames' usual spacing, while they stream
        self._stall_file = os.environ.get(STALL_ENV) or None
        self._pub_lock = threading.Lock()   # one publish at a time, on whichever thread
        self._running = False

    def set_rate(self, rate_hz: float, publish: str | None = None, max_rate_hz: float | None = None) -> None:
        """Change the schedule from the next tick on (a reload)."""
        self._change = (rate_hz, publish or ("on_data" if self.on_data else "fixed"),
                        max_rate_hz or 1.0 / self.min_gap)
        self.fresh.set()

    def start(self) -> None:
        self._running = True
        self._thread = threading.Thread(target=self._run, name="faced-tick", daemon=True)
        self._thread.start()

    def stop(self, timeout: float = 2.0) -> None:
        self._stop.set()
        self.fresh.set()
        if self._thread is not None:
            self._thread.join(timeout)
        # a publish under way on another thread ends first; none starts after this
        if self._pub_lock.acquire(timeout=timeout):
            self._running = False
            self._pub_lock.release()

    def notify(self, name: str | None = None) -> None:
        """A source has a fresh sample (any thread).  Published here, on the caller's
        thread, when the cap allows it now and no publish is under way; else the tick
        thread publishes it as soon as the cap allows."""
        if self.on_data and self._running and self._change is None and self._pub_lock.acquire(blocking=False):
            try:
                now = self.clock()
                if not self._stop.is_set() and now >= self._last_data_pub + self.min_gap:
                    self._publish_data(now)
                    return
            finally:
                self._pub_lock.release()
        self.fresh.set()

    def _publish_data(self, now: float) -> None:
        """A frame for fresh data (under the publishing lock)."""
        self._publish(now)
        gap, last = now - self._last_data_pub, self._data_gap
        # the data frames' usual spacing while they stream in (a moving mean), else None
        self._data_gap = (None if gap >= _STREAM * self.period else gap if last is None
                          else last + 0.25 * (gap - last))
        self._last_data_pub = now
        self.stats.on_data += 1

    def _publish(self, now: float) -> None:
        self.fresh.clear()  # this frame takes every sample that is there now
        t = time.perf_counter()
        try:
            self.tick(now)
        except Exception:  # a bug in one tick must not stop publishing
            if self.on_error is not None:
                self.on_error()
            log.exception("tick failed")
        self.stats.durations.add(time.perf_counter() - t)
        if self.on_tick is not None:
            self.on_tick(now)

    def _run(self) -> None:
        clock, stats = self.clock, self.stats
        t0 = clock()
        k = 0
        # fresh set = a sample not published yet (a notify that could not publish at once)
        while not self._stop.is_set():
            if self._stall_file is not None and os.path.exists(self._stall_file):
                with self._pub_lock:  # as a tick that hangs while it publishes
                    while os.path.exists(self._stall_file) and not self._stop.wait(0.01):
                        pass
            if self._change is not None:
                rate, publish, cap = self._change
                self.period, self.on_data, self.min_gap = 1.0 / rate, publish == "on_data", 1.0 / cap
                t0, k = clock(), 0
                self._change = None
                self.fresh.clear()  # set_rate's wake-up; a sample meanwhile goes with the next tick
            due = t0 + k * self.period
            now = clock()
            if self.on_data and (last := self._last_data_pub) + (cover := max(self.min_gap, self.period)) > due:
                # a data frame went out: the floor's next tick is one period after it
                if now >= due:
                    stats.merged += 1  # this tick came due covered
                t0, k = last + cover, 0
                due = t0
            if self.on_data and self.fresh.is_set():
                earliest = self._last_data_pub + self.min_gap
                if now >= earliest:
                    with self._pub_lock:  # a notify may have published it meanwhile
                        now = clock()
                        if (self.fresh.is_set() and now >= self._last_data_pub + self.min_gap
                                and not self._stop.is_set()):
                            self._publish_data(now)
                    continue
                if earliest < due:
                    # the cap's gap ends before the fixed tick: wait for it; data that comes
                    # meanwhile joins this frame
                    if self._stop.wait(earliest - now):
                        break
                    continue
            # while data streams in, a fixed tick that comes due when the next data frame is
            # expected (within _GRACE of a period) waits up to _GRACE for it: a source at 30 Hz
            # (or at the rate) lands just after the tick about as often as just before, and a
            # data frame then went out a moment after the fixed one (up to 90 frames/s, not 60)
            wait_to = due
            gap = self._data_gap
            if (self.on_data and gap is not None and now - self._last_data_pub < _STREAM * self.period
                    and abs(due - (self._last_data_pub + gap)) <= _GRACE * self.period):
                wait_to = due + _GRACE * self.period
            if wait_to > now:
                if self.on_data and not self.fresh.is_set():
                    self.fresh.wait(wait_to - now)
                else:
                    self._stop.wait(wait_to - now)
                continue
            late = now - wait_to
            if late > self.period:
                skipped = int(late / self.period)
                stats.missed += skipped
                k += skipped
                late = now - (t0 + k * self.period) - (wait_to - due)
            stats.lateness.add(max(0.0, late))
            k += 1
            with self._pub_lock:
                if self._stop.is_set():
                    break
                if self.on_data and now - self._last_data_pub < max(self.min_gap, self.period):
                    stats.merged += 1
                    continue  # a data frame went out meanwhile (the next pass re-phases)
                self._publish(now)  # it carries any pending sample
                stats.fixed += 1


__all__ = ["STALL_ENV", "TickLoop"]
