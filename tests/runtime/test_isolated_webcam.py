"""The webcam source runs in its own process by default (layer key isolate): its samples,
health and commands cross the process boundary, and a crash of that process is survived."""

import errno
import os
import shutil
import signal
import threading
import time

import pytest

from faced.devices.trackers.dlib import find_model
from faced.sources.webcam import LOADING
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


def _feed(fifo, model) -> threading.Thread | None:
    """Write the real model into the pipe the webcam process reads it from (None when
    nobody has the pipe open: nothing is waiting for it)."""
    try:
        fd = os.open(fifo, os.O_WRONLY | os.O_NONBLOCK)
    except OSError as err:
        if err.errno == errno.ENXIO:
            return None
        raise
    os.set_blocking(fd, True)

    def run() -> None:
        with os.fdopen(fd, "wb") as out, open(model, "rb") as src:
            shutil.copyfileobj(src, out)
    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    return thread


@pytest.mark.parametrize("isolate", [True, False], ids=["own-process", "daemon-process"])
def test_the_face_model_loads_while_the_daemon_publishes(carphone, tmp_path, isolate):
    """The model path is a pipe the test fills only once it has seen the daemon publish
    its other layers while the webcam source says it is loading the model: no timing.
    In its own process (the default) and, with dlib's compiled fit whose C library holds
    the GIL only briefly, in the daemon's process (``isolate = false``) on the source's
    processing thread."""
    fifo = tmp_path / "model.dat"
    os.mkfifo(fifo)
    extra = (f'[sources.webcam]\nisolate = {str(isolate).lower()}\nvideo = "{carphone}"\nloop = true\n'
             f'[sources.webcam.dlib]\nmodel = "{fifo}"\n')
    feeder = None
    with DaemonProcess(extra=extra) as d, d.subscriber(("frame",)) as sub:
        try:
            deadline = time.monotonic() + 60
            w = webcam_status(d)
            while w["message"] != LOADING and time.monotonic() < deadline:
                time.sleep(0.05)
                w = webcam_status(d)
            assert w["state"] == "waiting" and w["message"] == LOADING, w
            if not isolate:
                assert "process" not in w                               # in the daemon's process
            frames = [sub.next_frame(timeout=5.0) for _ in range(30)]
            assert all(f is not None for f in frames)
            seqs = [f["seq"] for f in frames]
            assert seqs == list(range(seqs[0], seqs[0] + 30))       # the daemon publishes
            assert all(f["sources"]["regions"]["mouth"] != "webcam" for f in frames)
            assert webcam_status(d)["message"] == LOADING           # the pipe is still empty
        finally:       # the webcam process opens the pipe once its imports are done
            deadline = time.monotonic() + 60
            while (feeder := _feed(fifo, find_model())) is None and time.monotonic() < deadline:
                time.sleep(0.05)
        assert feeder is not None, "the webcam source never opened the model"
        assert sub.wait_for(lambda f: f["sources"]["regions"]["mouth"] == "webcam", 60), d.log()
        deadline = time.monotonic() + 10      # its health follows every 0.25 s (the first
        # one after the load can report "ok" before its window holds a tracked frame)
        while (not ((w := webcam_status(d))["state"] == "ok" and w["tracking"]["faces"] > 0)
               and time.monotonic() < deadline):
            time.sleep(0.05)
        assert w["state"] == "ok" and w["tracking"]["faces"] > 0, w
        feeder.join(10)


def _webcam_samples(carphone, n=60):
    """The samples a real webcam source pushes on the carphone clip (in this process)."""
    from faced.sources.base import SourceContext
    from faced.sources.webcam import WebcamOptions, WebcamSource

    got = []
    box = {}
    ctx = SourceContext(notify=lambda name: got.append(box["src"]._latest))
    src = box["src"] = WebcamSource("webcam", WebcamOptions(video=str(carphone), realtime=False,
                                                            every_frame=True), ctx)
    src.start()
    try:
        deadline = time.monotonic() + 60
        while len(got) < n and time.monotonic() < deadline:
            time.sleep(0.05)
    finally:
        src.stop()
    assert len(got) >= n, src.health()
    return got


def test_a_packed_sample_carries_exactly_what_the_child_pushed(carphone):
    import pickle

    import numpy as np
    import pytest

    from faced.core.frame import Sample
    from faced.runtime.isolated import SamplePacker, SampleUnpacker

    packer, unpacker = SamplePacker(), SampleUnpacker()
    samples = _webcam_samples(carphone)
    assert any(s.extra["face"] for s in samples) and all(s.extra["aus"] for s in samples)
    packed = 0
    for s in samples:
        data = packer.pack(s)
        if data is None:            # a frame with a note string goes pickled
            assert "note" in s.extra
            continue
        packed += 1
        if packer.layout is not None:
            unpacker.set_layout(*pickle.loads(pickle.dumps(packer.layout)))
            packer.layout = None
        got = unpacker.unpack(data)
        assert np.array_equal(got.values, s.values) and got.values.dtype == np.float64
        assert np.array_equal(got.mask, s.mask) and got.mask.dtype == np.bool_
        assert (got.t, got.confidence) == (s.t, s.confidence)
        assert got.extra == s.extra
        assert {k: type(v) for k, v in got.extra.items()} == {k: type(v) for k, v in s.extra.items()}
        assert len(data) < len(pickle.dumps(("sample", s.values, s.mask, s.t, s.confidence, s.extra), -1))
    assert packed >= len(samples) // 2
    # what does not fit the packed form goes pickled; a message of an unannounced layout is refused
    v, m = np.zeros(4), np.ones(4, bool)
    assert packer.pack(Sample(v, m, 1.0, 1.0, {"note": "x"})) is None
    assert packer.pack(Sample(v, m, 1.0, 1.0, {"aus": {"AU01": None}})) is None
    assert packer.pack(Sample(v.astype(np.float32), m, 1.0, 1.0, {})) is None
    data = packer.pack(Sample(v, m, 1.0, 0.5, {"frame": 3}))
    assert data is not None and packer.layout is not None
    with pytest.raises(ValueError, match="layout"):
        unpacker.unpack(data)
    unpacker.set_layout(*packer.layout)
    got = unpacker.unpack(data)
    assert got.extra == {"frame": 3} and type(got.extra["frame"]) is int and got.confidence == 0.5
