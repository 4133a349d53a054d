"""The grid query's C extension (faced/core/_grid_kernel.py) against the Python query it
stands in front of: same weights everywhere (plain cells, refined cells near the sites,
outside the domain, on its edges), the same errors, a new table after every site change,
no leak of the tables it holds, and the Python query where the extension cannot build.
tests/core/test_natural_neighbour.py checks the (default, C) query against an independent
Voronoi reference."""

from __future__ import annotations

import gc
import sysconfig
import weakref

import numpy as np
import pytest

from faced.core import _grid_kernel
from faced.core.natural_neighbour import NaturalNeighbours, SiteError

EMOTIONS = np.array([(0, 0), (0, 1), (0.5, 0.866), (0.866, 0.5), (1, 0), (0.707, -0.707), (0, -1),
                     (-0.707, -0.707), (-1, 0), (-0.866, 0.5), (-0.5, 0.866)])


def pair(monkeypatch, sites, **kw) -> tuple[NaturalNeighbours, NaturalNeighbours]:
    fast = NaturalNeighbours(sites, method="grid", **kw)
    monkeypatch.setenv("FACED_RIG_KERNEL", "python")
    ref = NaturalNeighbours(sites, method="grid", **kw)
    monkeypatch.delenv("FACED_RIG_KERNEL")
    return fast, ref


def test_the_extension_builds_here_and_is_the_grid_query(monkeypatch):
    assert _grid_kernel.extension() is not None, _grid_kernel.last_error
    fast, ref = pair(monkeypatch, EMOTIONS)
    assert type(fast.weights).__name__ == "Grid" and fast.weights is fast._query
    assert ref.weights.__name__ == "query"          # the Python closure: the reference
    assert _grid_kernel.last_error == "FACED_RIG_KERNEL=python"     # says why the reference is Python
    assert _grid_kernel.extension() is not None and _grid_kernel.last_error == ""


@pytest.mark.parametrize("res", [8, 64, 129])
def test_same_weights_as_the_python_query_everywhere(monkeypatch, res):
    sites = np.vstack([EMOTIONS, np.random.default_rng(res).uniform(-0.95, 0.95, (5, 2))])
    fast, ref = pair(monkeypatch, sites, resolution=res)
    rng = np.random.default_rng(7)
    pts = np.vstack([rng.uniform(-1.4, 1.4, (6000, 2)),                    # inside and clamped
                     sites + rng.normal(0, 0.02, sites.shape),             # refined cells
                     sites,                                               # on the sites
                     [(-1, -1), (1, 1), (1, -1), (-1, 1), (1, 0.3), (0.3, 1), (-1, 0.999999)]])
    refined = 0
    for x, y in pts.tolist():
        a, b = fast.weights(x, y), ref.weights(x, y)
        assert a.dtype == np.float64 and a.shape == (len(sites),)
        assert np.abs(a - b).max() <= 1e-15, (x, y)
        refined += _cell(fast, x, y) in (fast._tables.near or {})
    assert refined > 20                                   # the hand-over to Python was exercised
    for x, y in sites.tolist():                           # a point on a site is that site
        w = fast.weights(x, y)
        assert w.max() == pytest.approx(1.0, abs=1e-12)


def _cell(nn: NaturalNeighbours, x: float, y: float) -> int:
    x0, y0, x1, y1 = nn.bounds
    sx, sy, last = nn._grid_scale
    x, y = min(max(x, x0), x1), min(max(y, y0), y1)
    return min(int((y - y0) * sy), last - 1) * last + min(int((x - x0) * sx), last - 1)


def test_numbers_of_any_kind_and_the_same_errors(monkeypatch):
    fast, ref = pair(monkeypatch, EMOTIONS)
    for x, y in ((np.float32(0.2), 1), (np.int64(0), np.float64(-0.3)), (True, 0.1), ("0.5", "-0.25")):
        assert np.abs(fast.weights(x, y) - ref.weights(x, y)).max() <= 1e-15, (x, y)
    with pytest.raises(SiteError, match="finite numbers"):
        fast.weights(float("nan"), 0.0)
    with pytest.raises(ValueError, match="could not convert"):
        fast.weights("a", 0.0)
    with pytest.raises(TypeError):
        fast.weights(0.0)
    assert np.abs(fast.weights_many([[0.1, 0.2], [3, -3]]) - ref.weights_many([[0.1, 0.2], [3, -3]])).max() <= 1e-15


def test_every_site_change_builds_a_new_table(monkeypatch):
    fast, ref = pair(monkeypatch, EMOTIONS)
    before = fast.weights
    for nn in (fast, ref):
        nn.move_site(3, 0.2, 0.4)
        nn.add_site(-0.4, -0.2)
        nn.remove_site(0)
    assert fast.weights is not before
    for x, y in np.random.default_rng(3).uniform(-1, 1, (2000, 2)).tolist():
        assert np.abs(fast.weights(x, y) - ref.weights(x, y)).max() <= 1e-15
    assert fast.weights(0.2, 0.4)[2] == pytest.approx(1.0)   # the moved site (index 3 -> 2)


def test_dropped_rigs_are_freed_with_their_tables():
    # the C query holds the Python query, which holds the rig: a cycle only the collector
    # can break, so the type must take part in garbage collection
    refs = []
    for k in range(20):
        nn = NaturalNeighbours(EMOTIONS * (1 - k / 100), method="grid")
        nn.weights(0.1, 0.1)
        refs.append(weakref.ref(nn))
        del nn
    gc.collect()
    assert [r() for r in refs] == [None] * 20


def test_bad_tables_are_refused_by_the_extension():
    mod = _grid_kernel.extension()
    assert mod is not None, _grid_kernel.last_error
    ok = (np.zeros((9, 4, 3)), bytes(9), -1.0, -1.0, 1.0, 1.0, 1.5, 1.5, 3, print)
    mod.Grid(*ok)
    for bad, what in (((np.zeros((9, 4, 3), np.float32),), "float64"), ((np.zeros((8, 4, 3)),), "float64"),
                      ((ok[0], bytes(8)), "bytes")):
        with pytest.raises(ValueError, match=what):
            mod.Grid(*bad, *ok[len(bad):])
    with pytest.raises(ValueError, match="callable"):
        mod.Grid(*ok[:-1], 42)


def test_without_headers_the_python_query_answers(monkeypatch, tmp_path):
    paths = dict(sysconfig.get_paths(), include=str(tmp_path))
    monkeypatch.setattr(_grid_kernel.sysconfig, "get_paths", lambda *a, **k: paths)
    nn = NaturalNeighbours(EMOTIONS, method="grid")
    assert nn.weights.__name__ == "query"
    assert "no Python C headers" in _grid_kernel.last_error and str(tmp_path) in _grid_kernel.last_error
    assert nn.weights(0.0, 1.0)[1] == pytest.approx(1.0)
