"""The tick loop's schedule on fresh data: which frame goes out as what, in which order.

A real TickLoop on its real clock, with a tick callable that records the loop's counters
when it is called (so the kind of every earlier frame is known).  Rates are slow (2 Hz
fixed, a cap of 1 Hz) so that the order, not the timing, is what is checked.
"""

from __future__ import annotations

import threading
import time

from faced.runtime.loop import TickLoop


class _Recorder:
    def __init__(self) -> None:
        self.loop: TickLoop | None = None
        self.calls: list[tuple[int, int]] = []   # (fixed, on_data) published before each call
        self.threads: list[str] = []               # the thread each frame was published on
        self.changed = threading.Condition()

    def tick(self, now: float) -> None:
        assert self.loop is not None
        st = self.loop.stats
        with self.changed:
            self.calls.append((st.fixed, st.on_data))
            self.threads.append(threading.current_thread().name)
            self.changed.notify_all()

    def wait(self, pred, timeout: float = 5.0) -> bool:
        with self.changed:
            return self.changed.wait_for(lambda: pred(self.loop.stats), timeout)


def _started(rate_hz: float, publish: str = "on_data", max_rate_hz: float = 1.0) -> tuple[_Recorder, TickLoop]:
    rec = _Recorder()
    loop = TickLoop(rec.tick, rate_hz=rate_hz, publish=publish, max_rate_hz=max_rate_hz)
    rec.loop = loop
    loop.start()
    return rec, loop


def _kinds(calls: list[tuple[int, int]], final: tuple[int, int]) -> list[str]:
    after = [*calls[1:], final]
    return ["fixed" if b[0] > a[0] else "data" for a, b in zip(calls, after)]


def test_data_after_a_fixed_tick_goes_out_at_once_and_data_within_the_cap_is_not_lost():
    rec, loop = _started(2.0)
    try:
        assert rec.wait(lambda st: st.fixed >= 1)            # the first fixed tick
        loop.fresh.set()                                       # data just after it
        assert rec.wait(lambda st: st.on_data >= 1 or st.fixed >= 2)
        assert loop.stats.on_data == 1, "the fixed tick delayed the data frame"
        loop.fresh.set()                                       # data within the cap's 1 s
        # it waits for the cap; the fixed ticks in the gap are merged, and the data still
        # goes out on its own when the gap ends (not dropped until some later tick)
        assert rec.wait(lambda st: st.on_data >= 2 or st.fixed >= 2, timeout=5.0)
        st = loop.stats
        assert (st.fixed, st.on_data) == (1, 2)
        assert st.merged >= 1
        final = (st.fixed, st.on_data)
    finally:
        loop.stop()
    assert _kinds(rec.calls[:3], final) == ["fixed", "data", "data"]


def test_fixed_publishing_ignores_fresh_data():
    rec, loop = _started(20.0, "fixed")
    try:
        for _ in range(5):
            loop.fresh.set()
            time.sleep(0.01)
        assert rec.wait(lambda st: st.fixed >= 5)
    finally:
        loop.stop()
    assert loop.stats.on_data == 0


def test_notify_publishes_on_the_sources_thread_and_the_cap_still_spaces_data_frames():
    rec, loop = _started(2.0)
    try:
        assert rec.wait(lambda st: st.fixed >= 1)
        source = threading.Thread(target=loop.notify, args=("webcam",), name="webcam-reader")
        source.start()
        source.join()
        # the frame went out inside notify, on the source's thread: no hand-off
        assert loop.stats.on_data == 1 and rec.threads[-1] == "webcam-reader"
        second = threading.Thread(target=loop.notify, args=("webcam",), name="webcam-reader-2")
        second.start()
        second.join()
        # within the cap's 1 s: not published there; the tick thread sends it when the gap ends
        assert loop.stats.on_data == 1
        assert rec.wait(lambda st: st.on_data >= 2 or st.fixed >= 2)
        assert loop.stats.on_data == 2 and rec.threads[-1] == "faced-tick"
    finally:
        loop.stop()
    # after stop nothing is published, on any thread
    n = len(rec.calls)
    loop.notify("webcam")
    assert len(rec.calls) == n


def test_the_stall_seam_stops_publishing_on_every_thread(tmp_path, monkeypatch):
    stall = tmp_path / "stall"
    monkeypatch.setenv("FACED_DEBUG_STALL_FILE", str(stall))
    rec, loop = _started(20.0, max_rate_hz=100.0)
    try:
        assert rec.wait(lambda st: st.fixed >= 2)
        stall.touch()
        held = 0                    # the loop is in the stall: it holds the lock for good
        deadline = time.monotonic() + 5.0
        while held < 5 and time.monotonic() < deadline:
            held = held + 1 if loop._pub_lock.locked() else 0
            time.sleep(0.01)
        assert held == 5
        n = len(rec.calls)
        loop.notify("webcam")       # a hung tick holds the publishing: nothing goes out
        assert len(rec.calls) == n and loop.fresh.is_set()
        stall.unlink()
        assert rec.wait(lambda st: st.on_data >= 1)   # the sample goes out after the stall
    finally:
        loop.stop()


def test_the_fixed_floor_restarts_one_period_after_a_data_frame():
    """A fixed tick covered by a data frame is merged and the next one comes one period
    after the data frame, whatever the old phase: data a tenth of a period after a fixed
    tick used to skip the next tick (0.9 period after the data) and leave a gap of 1.9
    periods, which with a 30 fps source at 60 Hz gave runs of 30 frames/s."""
    period = 0.25
    times: list[tuple[float, str]] = []
    loop: TickLoop | None = None

    def tick(now: float) -> None:
        assert loop is not None
        times.append((time.monotonic(), threading.current_thread().name))

    loop = TickLoop(tick, rate_hz=1 / period, publish="on_data", max_rate_hz=100.0)
    loop.start()
    gaps = []
    try:
        for _ in range(3):
            n = len(times)
            deadline = time.monotonic() + 5
            while len(times) == n and time.monotonic() < deadline:   # the next fixed tick
                time.sleep(0.005)
            time.sleep(0.1 * period)
            caller = threading.Thread(target=loop.notify, args=("osc",), name="data")
            caller.start()
            caller.join()
            assert times[-1][1] == "data", "the data frame went out at once, on its thread"
            sent = times[-1][0]
            while len(times) == n + 2 and time.monotonic() < deadline:  # the floor's next frame
                time.sleep(0.005)
            gaps.append((times[n + 2][0] - sent) / period)
            assert times[n + 2][1] == "faced-tick"
        merged = loop.stats.merged
    finally:
        loop.stop()
    # one period after the data frame (old rule: 1.9); the margin is scheduling noise
    assert all(0.9 <= g <= 1.45 for g in gaps), gaps
    assert merged >= 3
