"""The webcam source runs in its own process by default (layer key isolate): its samples,
health and commands cross the process boundary, and a crash of that process is survived."""

import os
import signal
import time

from faced.testing import DaemonProcess


def webcam_status(d):
    return d.ctl("status")["status"]["sources"]["webcam"]


def test_webcam_process_crash_is_restarted_and_publishing_goes_on(carphone):
    extra = f'[sources.webcam]\nvideo = "{carphone}"\nloop = true\n'
    with DaemonProcess(extra=extra, disable=("idle",)) as d, d.subscriber(("frame",)) as sub:
        assert sub.wait_for(lambda f: f["sources"]["regions"]["mouth"] == "webcam", 60), d.log()
        w = webcam_status(d)
        pid = w["process"]["pid"]
        assert w["process"]["alive"] and pid != d.proc.pid and w["process"]["daemon_pid"] == d.proc.pid
        assert w["kind"] == "webcam" and "camera" in w  # the child's own health crosses over
        # commands reach the child and come back with its answer
        r = d.ctl("calibrate")
        assert r["ok"] and r["calibrated"]["webcam"]["calibrating"] is True, r
        r = d.ctl("source.command", name="webcam", command="nonsense")
        assert r["ok"] is False and "no command 'nonsense'" in r["error"]
        # kill the tracker process: the layer fades out, the stream goes on, it comes back
        os.kill(pid, signal.SIGKILL)
        f = sub.wait_for(lambda f: f["sources"]["regions"]["mouth"] != "webcam", 10)
        assert f is not None
        seqs = [sub.next_frame(timeout=1.0)["seq"] for _ in range(20)]
        assert seqs == list(range(seqs[0], seqs[0] + 20))
        assert sub.wait_for(lambda f: f["sources"]["regions"]["mouth"] == "webcam", 60), d.log()
        w = webcam_status(d)
        assert w["process"]["restarts"] == 1 and w["process"]["exit_codes"] == [-signal.SIGKILL]
        assert w["process"]["pid"] != pid
        assert w["counters"]["process_exits"] == 1
        assert "its process exited with code -9" in d.log()
        # disabling the source ends its process
        assert d.ctl("source.disable", name="webcam")["ok"]
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and webcam_status(d)["process"]["alive"]:
            time.sleep(0.1)
        assert not webcam_status(d)["process"]["alive"]


def test_isolation_can_be_turned_off(carphone):
    extra = f'[sources.webcam]\nisolate = false\nvideo = "{carphone}"\nloop = true\n'
    with DaemonProcess(extra=extra, disable=("idle",)) as d, d.subscriber(("frame",)) as sub:
        assert sub.wait_for(lambda f: f["sources"]["regions"]["mouth"] == "webcam", 60), d.log()
        assert "process" not in webcam_status(d)
