"""The isolated webcam child process: SIGTERM to the daemon ends it, and repeated crashes
are restarted with a doubling delay while the daemon keeps publishing.

The webcam looks for a camera that does not exist, so the child runs (state waiting)
without a model or a video; the child is found through the status map and killed by PID."""

from __future__ import annotations

import os
import re
import signal
import time

from faced.testing import DaemonProcess

WEBCAM = '[sources.webcam]\ndevice = "/dev/video-faced-test-missing"\nretry_min_s = 0.5\n'


def webcam(d) -> dict:
    return d.ctl("status")["status"]["sources"]["webcam"]


def wait(pred, timeout: float, what: str):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        got = pred()
        if got:
            return got
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


def gone(pid: int) -> bool:
    """The process has exited (no such process, or a zombie nobody has reaped yet)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] == "Z"
    except FileNotFoundError:
        return True


def child_pid(d) -> int:
    return wait(lambda: (p := webcam(d)["process"]) and p["alive"] and p["pid"], 30.0, "the webcam process")


def test_sigterm_ends_the_isolated_child():
    d = DaemonProcess(extra=WEBCAM, disable=("idle",))
    pid = None
    try:
        d.start()
        pid = child_pid(d)
        assert pid != d.proc.pid and not gone(pid)
        assert d.stop(signal.SIGTERM) == 0
        wait(lambda: gone(pid), 10.0, f"webcam process {pid} to exit after the daemon's SIGTERM")
    finally:
        d.stop()
        if pid is not None and not gone(pid):
            os.kill(pid, signal.SIGKILL)
        d._tmp.cleanup()


def test_repeated_crashes_back_off_doubling_and_publishing_goes_on():
    with DaemonProcess(extra=WEBCAM, disable=("idle",)) as d, d.subscriber(("frame",)) as sub:
        pids, delays = [], []
        for crash in range(3):
            pid = child_pid(d)
            assert pid not in pids
            pids.append(pid)
            os.kill(pid, signal.SIGKILL)
            p = wait(lambda n=crash + 1: (p := webcam(d)["process"])["restarts"] == n and p, 30.0,
                     f"restart {crash + 1}")
            delays.append(p["backoff_s"])
        pid = child_pid(d)
        assert pid not in pids
        w = webcam(d)
        assert w["process"]["exit_codes"] == [-signal.SIGKILL] * 3 and w["counters"]["process_exits"] == 3
        assert delays == [1.0, 2.0, 4.0], d.log()          # it dies young, no sample: the delay doubles
        restart = r"exited with code -9 \(signal 9\); restart \d+ in ([0-9.]+) s"
        logged = [float(x) for x in re.findall(restart, d.log())]
        assert logged == delays, d.log()
        seqs = [sub.next_frame(timeout=2.0)["seq"] for _ in range(30)]
        assert seqs == list(range(seqs[0], seqs[0] + 30))  # publishing never stopped
        assert d.stop() == 0
        wait(lambda: gone(pid), 10.0, "the last webcam process to exit")
