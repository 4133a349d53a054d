"""The isolated source records each exit code of its child, even while other threads ask
for its health: multiprocessing reaps a child with waitpid, and two threads polling one
child race (the loser gets ECHILD and reads the code as None, which CI saw once)."""

from __future__ import annotations

import dataclasses
import os
import signal
import threading
import time

from faced.runtime.isolated import IsolatedSource
from faced.sources.webcam import WebcamSource


def test_exit_codes_survive_health_polled_from_other_threads():
    options = dataclasses.replace(WebcamSource.Options(), device="/dev/video-faced-test-missing")
    src = IsolatedSource(WebcamSource, "webcam", options, restart_max_s=0.2)
    stop = threading.Event()
    polls = [0, 0]

    def poll(i: int) -> None:
        while not stop.is_set():
            src.health()
            polls[i] += 1

    def child() -> int:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            p = src.health()["process"]
            if p["alive"] and p["pid"] not in killed:
                return p["pid"]
            time.sleep(0.01)
        raise AssertionError(f"no new child process: {src.health()}")

    killed: list[int] = []
    pollers = [threading.Thread(target=poll, args=(i,), daemon=True) for i in range(2)]
    src.start()
    try:
        for t in pollers:
            t.start()
        codes = []
        for n in range(1, 13):
            pid = child()
            killed.append(pid)
            os.kill(pid, signal.SIGKILL)
            deadline = time.monotonic() + 30
            while (p := src.health()["process"])["restarts"] < n and time.monotonic() < deadline:
                time.sleep(0.005)
            codes.append(p["exit_codes"][-1])
        assert p["restarts"] == 12 and min(polls) > 100, (p, polls)
        assert codes == [-signal.SIGKILL] * 12  # every code read
        assert src.health()["counters"]["process_exits"] == 12
    finally:
        stop.set()
        for t in pollers:
            t.join(5)
        src.stop()
    assert src.health()["process"]["alive"] is False
    for pid in killed:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            continue
        with open(f"/proc/{pid}/stat") as f:
            assert f.read().rsplit(")", 1)[1].split()[0] == "Z", f"child {pid} still runs"
