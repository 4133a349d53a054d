"""The tick loop: calls ``engine.tick`` at a fixed rate on a drift-free schedule.

Tick ``k`` is due at ``t0 + k / rate``; the loop sleeps until the next due time, so
errors never accumulate.  If the loop falls more than one period behind (a stalled
machine), the missed ticks are counted and the schedule jumps ahead instead of bursting.
Lateness (start time minus due time) and tick durations feed the status statistics.

Test seam: when the environment variable ``FACED_DEBUG_STALL_FILE`` names a path, the
tick thread stalls (runs no tick, sends no watchdog ping) for as long as that file
exists, as a tick that hangs would; the other threads go on.  Read when the loop is built; unset,
it costs nothing.  tests/runtime/test_claims_watchdog.py uses it.
"""

from __future__ import annotations

import logging
import os
import threading
import time
from collections.abc import Callable

log = logging.getLogger("faced.loop")

STALL_ENV = "FACED_DEBUG_STALL_FILE"


class TickLoop:
    def __init__(self, engine, rate_hz: float, clock: Callable[[], float] = time.monotonic,
                 on_tick: Callable[[float], None] | None = None) -> None:
        self.engine = engine
        self.clock = clock
        self.period = 1.0 / rate_hz
        self.on_tick = on_tick
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._rate_change: float | None = None
        self._stall_file = os.environ.get(STALL_ENV) or None

    def set_rate(self, rate_hz: float) -> None:
        self._rate_change = rate_hz

    def start(self) -> None:
        self._thread = threading.Thread(target=self._run, name="faced-tick", daemon=True)
        self._thread.start()

    def stop(self, timeout: float = 2.0) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout)

    def _run(self) -> None:
        clock = self.clock
        t0 = clock()
        k = 0
        while not self._stop.is_set():
            if self._stall_file is not None:
                while os.path.exists(self._stall_file) and not self._stop.wait(0.01):
                    pass
            if self._rate_change is not None:
                self.period = 1.0 / self._rate_change
                self._rate_change = None
                t0, k = clock(), 0
            due = t0 + k * self.period
            now = clock()
            wait = due - now
            if wait > 0:
                if self._stop.wait(wait):
                    break
                now = clock()
            late = now - due
            if late > self.period:
                skipped = int(late / self.period)
                self.engine.missed_ticks += skipped
                k += skipped
                due = t0 + k * self.period
                late = now - due
            self.engine.lateness.add(max(0.0, late))
            try:
                self.engine.tick(now)
            except Exception:  # noqa: BLE001 - a bug in one tick must not stop publishing
                self.engine.count("engine", "tick_errors")
                log.exception("tick %d failed", k)
            if self.on_tick is not None:
                self.on_tick(now)
            k += 1
