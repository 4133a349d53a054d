"""The C library of the compiled 68-point fit (faced/devices/trackers/ert_c.py): built
once into the cache and reused, rebuilt when damaged, parsing dlib's stream as the
numba parser does, and numba's kernel when there is no compiler.  Its landmarks against
dlib's: tests/devices/trackers/test_dlib.py."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from faced.devices.trackers import TrackerError, ert, ert_c
from faced.devices.trackers.dlib import find_model


def test_library_is_built_once_into_the_cache_and_a_damaged_one_rebuilt(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "a"))
    path = ert_c.library_path()
    assert path.parent == tmp_path / "a" / "faced" and not path.exists()
    k = ert_c.kernels()
    assert k is not None and path.is_file() and k.path == path
    assert ert_c.kernels() is k                      # once per process
    assert list(path.parent.iterdir()) == [path]     # no temporary files left behind
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "b"))
    broken = ert_c.library_path()
    broken.parent.mkdir(parents=True)
    broken.write_bytes(b"\x7fELF not a library")
    again = ert_c.kernels()
    assert again is not None and broken.read_bytes() == path.read_bytes()


def test_tokens_are_the_numba_parsers(tmp_path: Path) -> None:
    """The C parser of dlib's integer stream against ert._tokens_py run as plain Python,
    on the start of the real model and on a stream with a malformed integer (-1 - its offset)."""
    k = ert_c.kernels()
    assert k is not None
    with open(find_model(), "rb") as fh:
        head = np.frombuffer(fh.read(6000), np.uint8)
    for data in (head[:5000], np.concatenate([head[:3000], np.array([0x0F, 1, 2], np.uint8)])):
        want, want_end = ert._tokens_py(data.astype(np.int64))   # int64: Python arithmetic as numba's
        got, got_end = k.tokens(data)
        assert got_end == want_end
        np.testing.assert_array_equal(got, want)


def test_without_a_compiler_the_numba_kernel_fits(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    assert ert_c.kernels() is None and "no C compiler ($CC=" in ert_c.last_error
    with pytest.raises(TrackerError, match=r"the C fit could not be built \(RuntimeError: no C compiler"):
        ert.load_shape_model(find_model(), cache=False, kernel="c")
    m = ert.load_shape_model(find_model(), kernel="numba")
    assert m is not None and m.kernel == "numba"
    monkeypatch.delenv("CC")               # a failed build is not retried in the process: another cache
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "with-cc"))
    c = ert.load_shape_model(find_model(), kernel="c")
    assert c is not None and c.kernel == "c"
    rng = np.random.default_rng(4)
    gray = rng.integers(0, 256, (120, 160), dtype=np.uint8)
    for box in ((10, 10, 90, 90), (-40, -30, 60, 70), (100, 50, 200, 160)):   # partly outside too
        np.testing.assert_array_equal(c.fit(gray, box), m.fit(gray, box))
    with pytest.raises(ValueError, match="grey image"):
        c.fit(np.zeros((8, 8, 3), np.uint8), (0, 0, 7, 7))
