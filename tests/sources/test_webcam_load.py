"""In the daemon's own process (``isolate = false``) the webcam source loads the face
model on its processing thread when the load holds the GIL only briefly (dlib with the
compiled fit's C library): the daemon publishes meanwhile.  The model path is a pipe the
test fills only once it has seen that (no timing)."""

from __future__ import annotations

import errno
import os
import shutil
import threading
import time

from faced.devices.trackers.dlib import DlibOptions, DlibTracker, find_model
from faced.sources.webcam import LOADING
from faced.testing import DaemonProcess


def webcam_status(d):
    return d.ctl("status")["status"]["sources"]["webcam"]


def _feed(fifo, model) -> threading.Thread | None:
    """Write the real model into the pipe (None while nobody has it open for reading)."""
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


def test_which_trackers_load_beside_the_ticks(tmp_path, monkeypatch) -> None:
    assert DlibTracker.prepare_background_load(DlibOptions(fit="auto"))
    assert not DlibTracker.prepare_background_load(DlibOptions(fit="dlib"))    # dlib's deserialiser
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))                       # no C library built ...
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))                     # ... nor a compiler
    assert not DlibTracker.prepare_background_load(DlibOptions(fit="auto"))   # numba's start-up


def test_in_the_daemons_process_the_model_loads_while_it_publishes(carphone, tmp_path) -> None:
    fifo = tmp_path / "model.dat"
    os.mkfifo(fifo)
    extra = (f'[sources.webcam]\nisolate = false\nvideo = "{carphone}"\nloop = true\n'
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
            assert "process" not in w                                   # not isolated
            frames = [sub.next_frame(timeout=5.0) for _ in range(30)]
            assert all(f is not None for f in frames)
            seqs = [f["seq"] for f in frames]
            assert seqs == list(range(seqs[0], seqs[0] + 30))       # the daemon publishes
            assert all(f["sources"]["regions"]["mouth"] != "webcam" for f in frames)
            assert webcam_status(d)["message"] == LOADING           # the pipe is still empty
        finally:
            deadline = time.monotonic() + 60
            while (feeder := _feed(fifo, find_model())) is None and time.monotonic() < deadline:
                time.sleep(0.05)
        assert feeder is not None, "the webcam source never opened the model"
        assert sub.wait_for(lambda f: f["sources"]["regions"]["mouth"] == "webcam", 60), d.log()
        deadline = time.monotonic() + 10
        while (w := webcam_status(d))["state"] != "ok" and time.monotonic() < deadline:
            time.sleep(0.05)
        assert w["state"] == "ok" and w["tracking"]["faces"] > 0, w
        feeder.join(10)
