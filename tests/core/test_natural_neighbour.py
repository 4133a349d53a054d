"""Natural-neighbour (Sibson) coordinates: properties, and agreement with an independent
computation (scipy's Qhull Voronoi diagrams of the sites mirrored across the domain's
edges, intersected with a convex-polygon clipper written here, plus a raster estimate)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import ConvexHull, Voronoi

from faced.core.natural_neighbour import NaturalNeighbours, SiteError

BOX = (-1.0, -1.0, 1.0, 1.0)

# The paper's group's own layout (REFERENCES.md 4): neutral at the centre, ten on the circle.
EMOTION_SITES = np.array([
    (0, 0), (0, 1), (0.5, 0.866), (0.866, 0.5), (1, 0), (0.707, -0.707), (0, -1),
    (-0.707, -0.707), (-1, 0), (-0.866, 0.5), (-0.5, 0.866),
])
RNG = np.random.default_rng(20240607)
RANDOM_SITES = RNG.uniform(-0.9, 0.9, size=(8, 2))


# ---- the independent reference ---------------------------------------------------------

def _convex_region(vor: Voronoi, point_index: int) -> np.ndarray:
    region = vor.regions[vor.point_region[point_index]]
    assert -1 not in region, "mirrored diagram must bound every original cell"
    pts = vor.vertices[region]
    c = pts.mean(axis=0)
    order = np.argsort(np.arctan2(pts[:, 1] - c[1], pts[:, 0] - c[0]))
    return pts[order]


def _mirrored(points: np.ndarray, box=BOX) -> np.ndarray:
    x0, y0, x1, y1 = box
    m = [points]
    for axis, edge in ((0, x0), (0, x1), (1, y0), (1, y1)):
        r = points.copy()
        r[:, axis] = 2 * edge - r[:, axis]
        m.append(r)
    return np.vstack(m)


def _intersect_convex(subject: np.ndarray, clip: np.ndarray) -> list:
    """Sutherland-Hodgman: ``subject`` clipped by every edge of counter-clockwise ``clip``."""
    out = [tuple(p) for p in subject]
    for k in range(len(clip)):
        a, b = clip[k], clip[(k + 1) % len(clip)]
        inp, out = out, []
        if not inp:
            break
        for j in range(len(inp)):
            p, q = np.array(inp[j]), np.array(inp[(j + 1) % len(inp)])
            side_p = (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])
            side_q = (b[0] - a[0]) * (q[1] - a[1]) - (b[1] - a[1]) * (q[0] - a[0])
            if side_p >= 0:
                out.append(tuple(p))
            if (side_p >= 0) != (side_q >= 0):
                t = side_p / (side_p - side_q)
                out.append(tuple(p + t * (q - p)))
    return out


def _area(poly) -> float:
    if len(poly) < 3:
        return 0.0
    p = np.asarray(poly)
    return 0.5 * abs(np.dot(p[:, 0], np.roll(p[:, 1], -1)) - np.dot(p[:, 1], np.roll(p[:, 0], -1)))


def reference_sibson(sites: np.ndarray, q, box=BOX) -> np.ndarray:
    """Sibson weights from two Qhull Voronoi diagrams (without and with q), box-clipped by
    mirroring, and the area of the new cell's overlap with each old cell."""
    n = len(sites)
    old = Voronoi(_mirrored(sites, box))
    new = Voronoi(_mirrored(np.vstack([sites, [q]]), box))
    cell_q = _convex_region(new, n)
    areas = np.array([_area(_intersect_convex(cell_q, _convex_region(old, i))) for i in range(n)])
    return areas / areas.sum()


def raster_sibson(sites: np.ndarray, q, box=BOX, n_px: int = 1000) -> np.ndarray:
    """Sibson weights estimated by counting pixels (the paper's texture method)."""
    x0, y0, x1, y1 = box
    xs = x0 + (np.arange(n_px) + 0.5) / n_px * (x1 - x0)
    counts = np.zeros(len(sites))
    for row in np.array_split(np.arange(n_px), 10):
        ys = y0 + (row + 0.5) / n_px * (y1 - y0)
        px, py = np.meshgrid(xs, ys)
        p = np.stack([px.ravel(), py.ravel()], axis=1)
        d = ((p[:, None, :] - sites[None]) ** 2).sum(axis=2)
        dq = ((p - np.asarray(q)) ** 2).sum(axis=1)
        take = dq < d.min(axis=1)
        counts += np.bincount(d[take].argmin(axis=1), minlength=len(sites))
    return counts / counts.sum()


def _inside_hull(sites, pts):
    hull = ConvexHull(sites)
    eq = hull.equations
    return np.all(pts @ eq[:, :2].T + eq[:, 2] <= -1e-9, axis=1)


def _query_points(k: int) -> np.ndarray:
    return np.random.default_rng(7).uniform(-1, 1, size=(k, 2))


# ---- properties ------------------------------------------------------------------------

@pytest.mark.parametrize("sites", [EMOTION_SITES, RANDOM_SITES], ids=["emotions", "random"])
@pytest.mark.parametrize("method", ["exact", "grid"])
def test_weights_are_non_negative_and_sum_to_one_everywhere(sites, method):
    nn = NaturalNeighbours(sites, BOX, method=method)
    pts = np.vstack([_query_points(300), [[-1, -1], [1, 1], [1, -1], [-1, 1], [0.999, 0.0]]])
    for x, y in pts:
        w = nn.weights(x, y)
        assert w.shape == (len(sites),)
        assert np.all(w >= 0.0)
        assert w.sum() == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("sites", [EMOTION_SITES, RANDOM_SITES], ids=["emotions", "random"])
def test_a_query_on_a_site_gives_one_for_that_site(sites):
    nn = NaturalNeighbours(sites, BOX)
    for i, (x, y) in enumerate(sites):
        w = nn.weights(x, y)
        expected = np.zeros(len(sites))
        expected[i] = 1.0
        np.testing.assert_array_equal(w, expected)
        # ... and the weight tends to 1 as the query approaches the site.
        near = nn.weights(x + 1e-6, y - 1e-6)
        assert near[i] > 1 - 1e-4


@pytest.mark.parametrize("sites", [EMOTION_SITES, RANDOM_SITES], ids=["emotions", "random"])
def test_linear_precision_where_the_cell_lies_inside_the_domain(sites):
    """Sibson's coordinates reproduce the query (sum w_i s_i = q) wherever its new cell lies
    inside the domain (the box clips nothing).  Queries are drawn 400 at a time until at
    least 40 such points are checked, so the coverage does not depend on where random
    sites fall (one batch of 400 checked 11-105 of them over 119 site draws)."""
    nn = NaturalNeighbours(sites, BOX)
    rng = np.random.default_rng(7)
    checked = drawn = 0
    while checked < 40 and drawn < 20000:
        pts = rng.uniform(-1, 1, size=(400, 2))
        drawn += len(pts)
        for q in pts[_inside_hull(sites, pts)]:
            vor = Voronoi(np.vstack([sites, [q]]))
            region = vor.regions[vor.point_region[len(sites)]]
            if -1 in region or np.abs(vor.vertices[region]).max() > 1.0:
                continue  # the query's cell is cut by the domain: clipped shares, not linear
            w = nn.weights(*q)
            np.testing.assert_allclose(w @ sites, q, atol=1e-10)
            checked += 1
    assert checked >= 40, f"only {checked} of {drawn} queries have a cell inside the domain"


@pytest.mark.parametrize("sites", [EMOTION_SITES, RANDOM_SITES], ids=["emotions", "random"])
def test_exact_weights_match_two_qhull_voronoi_diagrams(sites):
    nn = NaturalNeighbours(sites, BOX)
    pts = np.vstack([_query_points(40), [[0.99, 0.98], [-0.9999, 0.3], [0.0, -0.999]]])
    for q in pts:
        np.testing.assert_allclose(nn.weights(*q), reference_sibson(sites, q), atol=1e-9)


def test_exact_weights_match_a_raster_count():
    nn = NaturalNeighbours(EMOTION_SITES, BOX)
    for q in [(0.3, -0.2), (0.9, 0.9), (-0.55, 0.1), (-1.0, 0.3)]:  # (-1, 0.3): on the edge
        np.testing.assert_allclose(nn.weights(*q), raster_sibson(EMOTION_SITES, q), atol=5e-3)


@pytest.mark.parametrize("method", ["exact", "grid"])
def test_weights_are_continuous_along_a_path_through_sites_and_outside_the_hull(method):
    nn = NaturalNeighbours(EMOTION_SITES, BOX, method=method)
    # A path from a corner, through neutral and the happy site, to the opposite corner.
    s = np.linspace(0.0, 1.0, 20001)
    path = np.stack([-1 + 2 * s, -1 + 2 * s ** 1.3], axis=1)
    path = np.vstack([path, np.linspace([1.0, 1.0], [1.0, 0.0], 5001),
                      np.linspace([1.0, 0.0], [-1.0, 0.0], 10001)])   # through three sites
    prev = nn.weights(*path[0])
    worst = 0.0
    for x, y in path[1:]:
        w = nn.weights(x, y)
        worst = max(worst, float(np.abs(w - prev).max()))
        prev = w
    step = 2.0 * np.sqrt(2) / 20000
    assert worst < 200 * step  # Lipschitz-like: no jump anywhere on the path


def test_grid_agrees_with_exact_and_improves_with_resolution():
    exact = NaturalNeighbours(EMOTION_SITES, BOX)
    pts = _query_points(500)
    ref = exact.weights_many(pts)
    errors = {}
    for res in (32, 64, 128):
        grid = NaturalNeighbours(EMOTION_SITES, BOX, method="grid", resolution=res)
        err = np.abs(grid.weights_many(pts) - ref)
        errors[res] = (err.max(), err.mean())
    assert errors[64][0] < 0.03          # stated in docs/rig.md: max error below 0.03 at 64
    assert errors[64][1] < 0.002
    assert errors[128][1] < errors[64][1] < errors[32][1]
    assert errors[128][0] < errors[32][0]


def test_batch_and_single_queries_agree():
    nn = NaturalNeighbours(RANDOM_SITES, BOX)
    pts = _query_points(50)
    np.testing.assert_allclose(nn.weights_many(pts), np.array([nn.weights(*p) for p in pts]), atol=1e-14)


# ---- edge behaviours -------------------------------------------------------------------

def test_fewer_than_three_and_collinear_sites_follow_the_same_definition():
    one = NaturalNeighbours([(0.2, 0.3)], BOX)
    np.testing.assert_array_equal(one.weights(-0.9, 0.9), [1.0])
    for sites in (np.array([(-0.5, 0.0), (0.5, 0.1)]),
                  np.array([(-0.6, 0.0), (0.0, 0.0), (0.6, 0.0)]),
                  np.array([(-0.5, -0.5), (0.0, 0.0), (0.5, 0.5), (0.9, 0.9)])):
        nn = NaturalNeighbours(sites, BOX)
        for q in _query_points(15):
            np.testing.assert_allclose(nn.weights(*q), reference_sibson(sites, q), atol=1e-9)
    # On the line through collinear sites the weights interpolate linearly between them.
    line = NaturalNeighbours(np.array([(-0.6, 0.0), (0.0, 0.0), (0.6, 0.0)]), BOX)
    w = line.weights(0.3, 0.0)
    assert w[1] == pytest.approx(w[2], abs=1e-12)
    assert w[0] == pytest.approx(0.0, abs=1e-12)


def test_zero_sites_raise_when_asked_and_sites_can_be_added():
    nn = NaturalNeighbours([], BOX, method="grid", resolution=16)
    with pytest.raises(SiteError, match="no sites"):
        nn.weights(0, 0)
    nn.add_site(0.1, 0.1)
    np.testing.assert_array_equal(nn.weights(0.5, 0.5), [1.0])


def test_coincident_and_outside_sites_are_clear_errors():
    with pytest.raises(SiteError, match=r"sites 0 and 2 coincide at \(0\.5, 0\.5\)"):
        NaturalNeighbours([(0.5, 0.5), (0, 0), (0.5, 0.5)], BOX)
    with pytest.raises(SiteError, match=r"site 1 at \(1\.5, 0\) is outside the domain"):
        NaturalNeighbours([(0, 0), (1.5, 0)], BOX)
    nn = NaturalNeighbours([(0, 0), (0.5, 0)], BOX)
    with pytest.raises(SiteError, match="coincide"):
        nn.move_site(1, 0.0, 0.0)
    with pytest.raises(SiteError, match=r"site index must be an integer in 0\.\.1; got 5"):
        nn.remove_site(5)
    with pytest.raises(SiteError, match="bounds"):
        NaturalNeighbours([(0, 0)], (1, 1, -1, -1))


@pytest.mark.parametrize("method", ["exact", "grid"])
def test_points_outside_the_domain_are_clamped(method):
    nn = NaturalNeighbours(EMOTION_SITES, BOX, method=method)
    np.testing.assert_array_equal(nn.weights(5.0, 7.0), nn.weights(1.0, 1.0))
    np.testing.assert_array_equal(nn.weights(-3.0, 0.25), nn.weights(-1.0, 0.25))


@pytest.mark.parametrize("method", ["exact", "grid"])
def test_add_move_remove_rebuild_the_tables(method):
    nn = NaturalNeighbours(EMOTION_SITES[:5], BOX, method=method, resolution=32)
    before = nn.weights(-0.5, -0.5)
    k = nn.add_site(-0.5, -0.5)
    assert k == 5 and len(nn) == 6
    fresh = NaturalNeighbours(np.vstack([EMOTION_SITES[:5], [(-0.5, -0.5)]]), BOX, method=method, resolution=32)
    np.testing.assert_allclose(nn.weights(-0.5, -0.5), fresh.weights(-0.5, -0.5), atol=1e-12)
    assert not np.allclose(nn.weights(-0.5, -0.5)[:5], before)
    nn.move_site(5, 0.4, -0.6)
    np.testing.assert_allclose(nn.sites[5], (0.4, -0.6))
    nn.remove_site(0)
    assert len(nn) == 5
    w = nn.weights(0.0, 0.0)
    assert w.shape == (5,) and w.sum() == pytest.approx(1.0)


def test_cells_tile_the_domain():
    nn = NaturalNeighbours(RANDOM_SITES, BOX)
    areas = [_area(c) for c in nn.cells()]
    assert sum(areas) == pytest.approx(4.0, abs=1e-12)


# ---- the grid query against its definition ---------------------------------------------

def _grid_reference(sites, res, pts):
    """The grid method as defined: the table's node weights (built as the table is, in
    float32), a bilinear blend of the four corners with factors (1-fx)(1-fy), fx(1-fy),
    (1-fx)fy, fx fy, then the smoothstep blend into the exact weights near a site."""
    grid = NaturalNeighbours(sites, BOX, method="grid", resolution=res)
    exact = NaturalNeighbours(sites, BOX)
    lin = np.linspace(-1.0, 1.0, res)
    gx, gy = np.meshgrid(lin, lin)
    nodes = grid._exact_chunked(grid._tables, gx.ravel(), gy.ravel(), np.float32).reshape(res, res, -1)
    last = res - 1
    rad = 2.5 * 2.0 / last
    out = []
    for x, y in pts:
        u, v = (x + 1.0) * (last / 2.0), (y + 1.0) * (last / 2.0)
        c, r = min(int(u), last - 1), min(int(v), last - 1)
        fx, fy = u - c, v - r
        corners = np.stack([nodes[r, c], nodes[r, c + 1], nodes[r + 1, c], nodes[r + 1, c + 1]], axis=1)
        w = corners.dot(((1 - fx) * (1 - fy), fx * (1 - fy), (1 - fx) * fy, fx * fy))
        d = np.hypot(sites[:, 0] - x, sites[:, 1] - y).min()
        if d < rad:
            a = 1.0 - d / rad
            a = a * a * (3.0 - 2.0 * a)
            w = a * exact.weights(x, y) + (1.0 - a) * w
        out.append(w)
    return grid, np.array(out)


@pytest.mark.parametrize("res", [16, 64])
def test_grid_query_is_the_bilinear_blend_of_its_node_table(res):
    pts = np.vstack([_query_points(400), [[-1.0, -1.0], [1.0, 1.0], [1.0, -0.3], [0.2, 1.0], [0.0, 0.0]]])
    grid, ref = _grid_reference(EMOTION_SITES, res, pts)
    got = np.array([grid.weights(x, y) for x, y in pts])
    assert np.abs(got - ref).max() < 1e-12
    np.testing.assert_allclose(grid.weights_many(pts), got, atol=0, rtol=0)
    np.testing.assert_array_equal(grid.weights(5.0, -7.0), grid.weights(1.0, -1.0))   # clamped first


def test_grid_queries_from_several_threads_at_once_give_the_single_thread_results():
    import sys
    import threading

    grid = NaturalNeighbours(EMOTION_SITES, BOX, method="grid", resolution=64)
    pts = _query_points(300)
    want = np.array([grid.weights(x, y) for x, y in pts])
    got: dict[int, np.ndarray] = {}

    def run(k):
        got[k] = np.array([grid.weights(x, y) for _ in range(5) for x, y in pts])

    old = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)      # switch threads as often as the interpreter can
    try:
        ths = [threading.Thread(target=run, args=(k,)) for k in range(4)]
        for th in ths:
            th.start()
        for th in ths:
            th.join()
    finally:
        sys.setswitchinterval(old)
    for k in range(4):
        np.testing.assert_array_equal(got[k], np.tile(want, (5, 1)))
