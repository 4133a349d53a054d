"""`faced record` against a real daemon, then `faced export` of what it wrote."""

from __future__ import annotations

import functools
import json
import signal
import subprocess
import sys
import time

from faced.testing import DaemonProcess
from viewer_testlib import free_port, validate
from support.cli import faced_cli


run = functools.partial(faced_cli, timeout=120)


def test_record_then_export(tmp_path):
    take = tmp_path / "take.jsonl"
    with DaemonProcess(disable=("idle",)) as d:
        assert d.ctl("constant.set", weights={"jawOpen": 0.6, "headYaw": 12.0})["ok"]
        time.sleep(0.2)
        proc = run("record", "--out", str(take), "--seconds", "1.0", "--zmq", d.zmq_endpoint)
    assert proc.returncode == 0, proc.stderr
    assert "frames" in proc.stderr
    lines = take.read_text().splitlines()
    head = json.loads(lines[0])
    assert head["faced_take"] == 1 and head["zmq"] == d.zmq_endpoint
    frames = [json.loads(x) for x in lines[1:]]
    assert len(frames) >= 30                              # about 60 at 60 Hz
    assert all(f["recv"] >= f["frame"]["t"] - 0.01 for f in frames)
    assert frames[-1]["frame"]["weights"]["jawOpen"] == 0.6
    assert abs(frames[-1]["frame"]["head"]["yaw"] - 12.0) < 1e-9
    seqs = [f["frame"]["seq"] for f in frames]
    assert seqs == sorted(seqs)

    out = tmp_path / "take.glb"
    proc = run("export", str(take), "--out", str(out), "--csv", str(tmp_path / "take.csv"))
    assert proc.returncode == 0, proc.stderr
    assert f"{len(frames)} frames" in proc.stdout
    report = validate(out)
    assert report["errors"] == 0, report["messages"]
    assert report["info"]["animationCount"] == 1
    rows = (tmp_path / "take.csv").read_text().splitlines()
    assert len(rows) == len(frames) + 1


def test_record_stops_on_sigterm_and_the_take_is_usable(tmp_path):
    take = tmp_path / "take.jsonl"
    with DaemonProcess(disable=("idle",)) as d:
        p = subprocess.Popen([sys.executable, "-m", "faced", "record", "--out", str(take), "--zmq", d.zmq_endpoint],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            deadline = time.monotonic() + 30
            while time.monotonic() < deadline and (not take.exists() or len(take.read_text().splitlines()) < 20):
                time.sleep(0.1)
        finally:
            p.send_signal(signal.SIGTERM)
            _out, err = p.communicate(timeout=20)
    assert p.returncode == 0, err
    assert len(take.read_text().splitlines()) >= 20
    assert run("export", str(take), "--out", str(tmp_path / "t.glb")).returncode == 0


def test_record_without_a_daemon_says_so(tmp_path):
    proc = run("record", "--out", str(tmp_path / "t.jsonl"), "--wait", "1",
               "--zmq", f"tcp://127.0.0.1:{free_port()}")
    assert proc.returncode == 2
    assert "no frame received" in proc.stderr and "is `faced run` publishing" in proc.stderr
    proc = run("record", "--out", str(tmp_path / "t.jsonl"), "--seconds", "-1")
    assert proc.returncode == 2 and "--seconds" in proc.stderr
    proc = run("record", "--out", str(tmp_path / "no" / "dir" / "t.jsonl"), "--wait", "1")
    assert proc.returncode == 2 and "--out" in proc.stderr
