"""Which trackers the webcam source may load beside the ticks in the daemon's own process
(``isolate = false``): those whose load holds the GIL only briefly (dlib with the compiled
fit's C library).  tests/runtime/test_isolated_webcam.py loads one in a running daemon."""

from __future__ import annotations

from faced.devices.trackers.dlib import DlibOptions, DlibTracker


def test_which_trackers_load_beside_the_ticks(tmp_path, monkeypatch) -> None:
    assert DlibTracker.prepare_background_load(DlibOptions(fit="auto"))
    assert not DlibTracker.prepare_background_load(DlibOptions(fit="dlib"))    # dlib's deserialiser
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))                       # no C library built ...
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))                     # ... nor a compiler
    assert not DlibTracker.prepare_background_load(DlibOptions(fit="auto"))   # numba's start-up
