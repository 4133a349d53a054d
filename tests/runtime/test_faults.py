"""Faults a running daemon must ride out: its tracker process killed again and again, the
camera's video file vanishing, the disk filling up under `faced record`, SIGTERM while it
starts, SIGHUP while it reloads.  Each stays visible in status, and no frame is lost
for subscribers."""

import json
import os
import resource
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from faced.export.take import read_take
from faced.testing import DaemonProcess, die_with_parent


def _status(d):
    r = d.ctl("status")
    assert r["ok"], r
    return r["status"]


def _wait(pred, timeout, step=0.05):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        got = pred()
        if got:
            return got
        time.sleep(step)
    return None


def _video_extra(path, **more):
    lines = [f'video = "{path}"', "loop = true", *(f"{k} = {json.dumps(v)}" for k, v in more.items())]
    return "[sources.webcam]\n" + "\n".join(lines) + "\n"


def test_tracker_process_killed_repeatedly_backs_off(carphone, seq_recorder):
    with DaemonProcess(extra=_video_extra(carphone), disable=("idle",), ready_timeout=60) as d:
        rec = seq_recorder(d.zmq_endpoint)
        assert rec.wait_frames(10)
        first = rec.seqs[0]
        delays = []
        for n in range(3):
            proc = _wait(lambda: (p := _status(d)["sources"]["webcam"]["process"])["alive"] and p, 60)
            assert proc, d.log()[-3000:]
            os.kill(proc["pid"], signal.SIGKILL)
            # while it waits, status shows the delay before the next restart
            # (the previous restart's state can still show for a moment after the kill: wait for this one)
            w = _wait(lambda n=n: (s := _status(d)["sources"]["webcam"])["process"]["restart_in_s"] is not None
                      and f"restart {n + 1} in" in s["message"] and s, 10)
            assert w, d.log()[-3000:]
            assert w["state"] == "error" and f"restart {n + 1} in" in w["message"], w["message"]
            delays.append(w["process"]["backoff_s"])
        assert delays == [1.0, 2.0, 4.0], delays   # it kept dying young: the delay doubles
        w = _wait(lambda: (s := _status(d)["sources"]["webcam"])["process"]["alive"]
                  and s["process"]["restarts"] == 3 and s, 60)
        assert w and w["process"]["exit_codes"][-3:] == [-9, -9, -9], w
        assert d.proc.poll() is None
        assert rec.wait_frames(30)
        assert [g for g in rec.gaps() if g[0] >= first] == []


def test_camera_file_vanishing_mid_run(carphone, tmp_path, seq_recorder):
    video = tmp_path / "camera.mp4"
    shutil.copy(carphone, video)
    extra = _video_extra(video, retry_min_s=0.2, retry_max_s=0.5, isolate=False)
    with DaemonProcess(extra=extra, disable=("idle",), ready_timeout=60) as d:
        rec = seq_recorder(d.zmq_endpoint)
        assert _wait(lambda: _status(d)["sources"]["webcam"]["state"] == "ok", 60), d.log()[-3000:]
        assert rec.wait_frames(10)   # the recorder has joined before the fault
        first = rec.seqs[-1]
        video.unlink()
        w = _wait(lambda: (s := _status(d)["sources"]["webcam"])["state"] in ("waiting", "error") and s, 30)
        assert w, "the webcam source should report the vanished file"
        assert "camera.mp4" in w["message"] or "video" in w["message"], w["message"]
        shutil.copy(carphone, video)       # it comes back
        assert _wait(lambda: _status(d)["sources"]["webcam"]["state"] == "ok", 30), d.log()[-3000:]
        assert d.proc.poll() is None and rec.wait_frames(30)
        assert [g for g in rec.gaps() if g[0] >= first] == []


def _record(d, out: Path, frames: int, preexec=None):
    return subprocess.run([sys.executable, "-m", "faced", "record", "--zmq", d.zmq_endpoint, "--out", str(out),
                           "--frames", str(frames), "--wait", "20"],
                          capture_output=True, text=True, timeout=120, preexec_fn=preexec)


def _check_partial_take(out: Path, r: subprocess.CompletedProcess):
    assert r.returncode == 2, (r.returncode, r.stderr)
    assert "recording stopped" in r.stderr and "is kept in" in r.stderr, r.stderr
    with open(out) as f:
        take, stop = read_take(f)
    assert stop is None, stop            # whole lines only: nothing truncated
    kept = int(r.stderr.split("take so far (")[1].split(" frames")[0])
    assert kept > 10 and take.n + take.dropped_times == kept, (kept, take.n)
    assert out.read_bytes().endswith(b"\n")


def test_file_size_limit_while_recording_keeps_the_take(tmp_path):
    limit = 200_000

    def small_files():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    with DaemonProcess(rate_hz=120.0) as d:
        out = tmp_path / "take.jsonl"
        r = _record(d, out, 100_000, small_files)
        _check_partial_take(out, r)
        assert "File too large" in r.stderr, r.stderr
        assert out.stat().st_size <= limit
        assert d.proc.poll() is None


def test_disk_full_while_recording_keeps_the_take(tmp_path):
    mnt = tmp_path / "small"
    mnt.mkdir()
    m = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(mnt)], capture_output=True, text=True)
    if m.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs here ({m.stderr.strip()}); the RLIMIT_FSIZE test covers the path")
    try:
        with DaemonProcess(rate_hz=120.0) as d:
            out = mnt / "take.jsonl"
            r = _record(d, out, 100_000)
            _check_partial_take(out, r)
            assert "No space left on device" in r.stderr, r.stderr
    finally:
        subprocess.run(["umount", str(mnt)], check=True)


def _group_alive(pgid: int) -> list[int]:
    out = []
    for p in Path("/proc").iterdir():
        if not p.name.isdigit():
            continue
        try:
            stat = (p / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(stat[2]) == pgid and stat[0] != "Z":
            out.append(int(p.name))
    return out


@pytest.mark.parametrize("delay", [0.3, 1.0, 2.5])
def test_sigterm_during_startup(delay, carphone):
    d = DaemonProcess(extra=_video_extra(carphone))
    log = open(d.log_path, "wb")
    proc = subprocess.Popen([sys.executable, "-m", "faced", "run", "--config", str(d.config_path)],
                            stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
                            preexec_fn=die_with_parent())
    try:
        time.sleep(delay)
        os.kill(proc.pid, signal.SIGTERM)
        code = proc.wait(30)
        assert code in (0, -signal.SIGTERM), (code, d.log())
        assert "Traceback" not in d.log(), d.log()
        # nothing of it is left behind (its tracker process included)
        assert _wait(lambda: not _group_alive(proc.pid), 10), _group_alive(proc.pid)
    finally:
        if proc.poll() is None:
            os.kill(proc.pid, signal.SIGKILL)
            proc.wait(5)
        for pid in _group_alive(proc.pid):
            os.kill(pid, signal.SIGKILL)
        log.close()
        d._tmp.cleanup()


def test_sighup_during_reload(seq_recorder):
    with DaemonProcess() as d:
        rec = seq_recorder(d.zmq_endpoint)
        assert rec.wait_frames(10)
        first = rec.seqs[0]
        stop = threading.Event()
        replies = []

        def reloads():
            with d.control() as c:
                while not stop.is_set():
                    replies.append(c.request("reload"))

        t = threading.Thread(target=reloads)
        t.start()
        try:
            for _ in range(20):
                d.signal(signal.SIGHUP)
                time.sleep(0.1)
        finally:
            stop.set()
            t.join(30)
        assert d.proc.poll() is None, d.log()[-3000:]
        # each reload either ran or was told to try again (one at a time, rate-limited)
        assert replies and all(r["ok"] or "again" in r.get("error", "") for r in replies), replies[:3]
        assert any(r["ok"] for r in replies)
        st = _status(d)
        assert st["counters"]["engine"]["reloads"] >= 2 and st["last_reload_error"] is None
        assert rec.wait_frames(30)
        assert [g for g in rec.gaps() if g[0] >= first] == []
        assert "Traceback" not in d.log()


def test_audio_device_disappearing(pulse, seq_recorder):
    extra = ('[sources.lipsync]\ninput = "mic"\ndevice = "pulse"\npulse_source = "vsink.monitor"\n'
             "rate = 48000\nblock = 480\n")
    with DaemonProcess(extra=extra, env=pulse.env) as d:
        rec = seq_recorder(d.zmq_endpoint)
        assert _wait(lambda: _status(d)["sources"]["lipsync"]["state"] == "ok", 30), d.log()[-3000:]
        assert rec.wait_frames(10)   # the recorder has joined before the fault
        first = rec.seqs[-1]
        pulse.stop()                          # the sound server and its "microphone" are gone
        h = _wait(lambda: (s := _status(d)["sources"]["lipsync"])["state"] in ("waiting", "error") and s, 30)
        assert h and h["message"], d.log()[-3000:]
        assert d.proc.poll() is None and rec.wait_frames(30)
        pulse.start()                         # and back
        assert _wait(lambda: _status(d)["sources"]["lipsync"]["state"] == "ok", 60), d.log()[-3000:]
        assert rec.wait_frames(30)
        assert [g for g in rec.gaps() if g[0] >= first] == []
