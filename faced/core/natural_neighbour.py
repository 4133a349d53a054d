"""Natural-neighbour (Sibson) coordinates of a point among 2D sites, in a bounded domain.

Consumes: sites (an ``(n, 2)`` array of positions inside a rectangular domain) and query
points.  Emits: one weight per site (a numpy array), the share of the query's Voronoi
cell that it takes from each site's cell (Sibson 1981; the paper's section II.B).

Definition used everywhere in the domain ``B = [x0, x1] x [y0, y1]``::

    V_i   = { p in B : |p - s_i| <= |p - s_j| for all j }          (old cells, clipped)
    A_i(q) = area( V_i  intersected with  { p : |p - q| < |p - s_i| } )
    w_i(q) = A_i(q) / sum_j A_j(q)

Inside ``V_i`` the nearest old site is ``s_i``, so the part of the query's new cell
taken from ``V_i`` is ``V_i`` cut by one half-plane (the bisector of ``q`` and ``s_i``).
The cells are built once per site set; a query is ``n`` half-plane cuts, vectorised.

Behaviour at the edges (documented in docs/rig.md, tested in tests/core/test_natural_neighbour.py):

* Weights are non-negative, sum to 1 and are continuous in ``q`` over the whole domain,
  inside and outside the sites' convex hull (the cells are clipped to ``B``, as the
  paper's 64x64 texture is; MetPy and CGAL return nothing outside the hull).
* A query on a site (closer than ``1e-9`` of the domain size) gets exactly 1 for that
  site (the exact method); the limit is the same, so this is continuous.
* Linear precision (``sum w_i s_i == q``) holds wherever the query's unbounded Voronoi
  cell lies inside ``B``: inside the hull away from its edges.  Close to the hull
  boundary and outside it the cell is cut by the domain and the weights are the clipped
  shares instead (still continuous, still summing to 1).
* One site: weight 1 everywhere.  Two sites, or collinear sites: the clipped cells are
  half-planes or strips of ``B`` and the same formula applies (no Delaunay is needed).
* Zero sites: ``weights`` raises :class:`SiteError`.  Coincident sites (closer than
  ``1e-9`` of the domain size) and sites outside the domain raise :class:`SiteError`
  when they are given.  Query points outside the domain are clamped to it.

Two methods (the paper's two strategies):

* ``"exact"``: the formula above, per query.
* ``"grid"``: an ``N x N`` table of every site's weight at the nodes of a regular grid
  spanning ``B`` (nodes on the domain's edges included), rebuilt only when the sites
  change; a query is a bilinear blend of the four surrounding nodes.  Within 2.5 grid
  cells of a site the result is blended smoothly (smoothstep of the distance) into the
  exact weights, so a point resting on an expression gives exactly that expression and
  the result stays continuous.  Blends of weight vectors stay non-negative and sum to
  1; the error against ``"exact"`` shrinks with ``N`` (bench/rig.py measures it).

Pure module: numpy only, no threads or clocks (the grid's C query, :mod:`._grid_kernel`,
is the same arithmetic, built where a compiler is).  Instances are safe to query from one
thread while another changes the sites (each change swaps in a new immutable table).
"""

from __future__ import annotations

import threading
from array import array
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from faced.core._grid_kernel import accelerate
from faced.errors import FacedError

__all__ = ["NaturalNeighbours", "SiteError", "clip_halfplane", "clipped_cells", "polygon_area"]

Method = Literal["exact", "grid"]

#: Relative tolerance (of the domain's larger side) for coincident sites and on-site queries.
REL_TOL = 1e-9
#: Radius, in grid cells, of the exact refinement around each site (grid method).
REFINE_CELLS = 2.5
#: Queries per chunk when the grid table is built (bounds the temporary memory).
_CHUNK = 256


class SiteError(FacedError, ValueError):
    """The sites cannot define natural-neighbour coordinates (none, coincident, outside)."""


# ---- polygon helpers (pure python, used at build time and by callers) ------------------

def clip_halfplane(poly: list[tuple[float, float]], a: float, b: float, c: float) -> list[tuple[float, float]]:
    """The part of convex polygon ``poly`` where ``a*x + b*y <= c`` (vertices in order)."""
    out: list[tuple[float, float]] = []
    n = len(poly)
    if n == 0:
        return out
    for k in range(n):
        px, py = poly[k]
        qx, qy = poly[(k + 1) % n]
        dp = a * px + b * py - c
        dq = a * qx + b * qy - c
        if dp <= 0.0:
            out.append((px, py))
        if (dp <= 0.0) != (dq <= 0.0):
            t = dp / (dp - dq)
            out.append((px + t * (qx - px), py + t * (qy - py)))
    return out


def polygon_area(poly: Sequence[tuple[float, float]]) -> float:
    """Signed area (counter-clockwise positive) of a simple polygon."""
    n = len(poly)
    return 0.5 * sum(poly[k][0] * poly[(k + 1) % n][1] - poly[(k + 1) % n][0] * poly[k][1] for k in range(n))


def clipped_cells(sites: np.ndarray, bounds: tuple[float, float, float, float]) -> list[list[tuple[float, float]]]:
    """Each site's Voronoi cell clipped to the rectangle ``bounds`` (counter-clockwise)."""
    x0, y0, x1, y1 = bounds
    box = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
    cells = []
    pts = [(float(x), float(y)) for x, y in sites]
    for i, (sx, sy) in enumerate(pts):
        poly = box
        si2 = sx * sx + sy * sy
        for j, (tx, ty) in enumerate(pts):
            if j == i:
                continue
            # |p - s_i|^2 <= |p - s_j|^2  <=>  2 p.(s_j - s_i) <= |s_j|^2 - |s_i|^2
            poly = clip_halfplane(poly, 2.0 * (tx - sx), 2.0 * (ty - sy), tx * tx + ty * ty - si2)
            if not poly:
                break
        cells.append(poly)
    return cells


# ---- the prepared tables ---------------------------------------------------------------

@dataclass(frozen=True)
class _Tables:
    """Everything a query needs, built once per site set (immutable, swapped atomically).

    The clipped cells are kept as one flat list of directed edges ``a -> b`` (all cells,
    counter-clockwise, cell after cell), each with the site of its cell; per-cell sums
    are ``np.add.reduceat`` over ``start``.
    """

    sites: np.ndarray          # (n, 2)
    edges: np.ndarray          # (4, E): ax, ay, bx, by
    owner: np.ndarray          # (2, E): sx, sy of the edge's cell
    start: np.ndarray          # (n,) index of each cell's first edge
    grid: np.ndarray | None    # ((N-1)*(N-1), 4, n) bilinear coefficients per grid cell, or None
    near: dict[int, tuple[int, ...]] | None = None   # grid cell -> sites within the refinement radius


def _edge_list(polys: list[list[tuple[float, float]]], sites: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``edges``, ``owner`` and ``start`` of :class:`_Tables` from the clipped cells."""
    a = [p for poly in polys for p in poly]
    b = [poly[(k + 1) % len(poly)] for poly in polys for k in range(len(poly))]
    owner = [i for i, poly in enumerate(polys) for _ in poly]
    a_arr = np.asarray(a, dtype=float).reshape(-1, 2)
    b_arr = np.asarray(b, dtype=float).reshape(-1, 2)
    edges = np.ascontiguousarray(np.hstack([a_arr, b_arr]).T)
    own = np.ascontiguousarray(sites[owner].reshape(-1, 2).T)
    start = np.cumsum([0] + [len(poly) for poly in polys[:-1]]).astype(np.intp) if polys else np.zeros(0, np.intp)
    return edges, own, start


def _sibson_areas(t: _Tables, qx: float | np.ndarray, qy: float | np.ndarray,
                  dtype: type = np.float64) -> tuple[np.ndarray, np.ndarray]:
    """Twice the areas A_i(q), and the squared distances |q - s_i|^2.

    ``qx``, ``qy``: floats (one query: returns two (n,) arrays) or (M, 1) arrays (M
    queries: returns (M, n)).  The grid is built in float32 (rounding near 1e-7, far
    below the grid's own error); single queries and ``weights_many`` use float64.
    """
    # Everything relative to q: p' = p - q, s' = s_i - q.  The new cell's side of the
    # bisector is d(p) = |p'|^2 - |p' - s'|^2 = 2 p'.s' - |s'|^2 <= 0.
    e = t.edges if dtype is np.float64 else t.edges.astype(dtype)
    o = t.owner if dtype is np.float64 else t.owner.astype(dtype)
    ax, ay, bx, by = e[0] - qx, e[1] - qy, e[2] - qx, e[3] - qy
    sx, sy = o[0] - qx, o[1] - qy
    s2 = sx * sx + sy * sy
    da = 2.0 * (ax * sx + ay * sy) - s2
    db = 2.0 * (bx * sx + by * sy) - s2
    pa, pb = np.abs(da), np.abs(db)
    den = pa + pb
    flat = den == 0.0                   # an edge on the cutting line counts as inside
    den += flat
    ina, inb = da <= 0.0, db <= 0.0
    # The fraction of each edge inside: 1, 0, or the crossing share (|d_a| of the edge
    # when it leaves the half-plane, |d_b| when it enters) - one formula for all cases.
    frac = (pa * ina + pb * inb + flat) / den
    # Where each edge meets the cutting line (used for the crossing edges only).
    cx = (pb * ax + pa * bx) / den
    cy = (pb * ay + pa * by) / den
    ex = ina > inb                      # the edge leaves the half-plane
    en = ina < inb                      # the edge enters it
    rows = np.stack([frac * (ax * by - ay * bx), cx * ex, cy * ex, cx * en, cy * en])
    r = np.add.reduceat(rows, t.start, axis=-1)
    # Shoelace over the kept parts of the edges, plus the closing edge along the cutting
    # line from the exit point to the entry point.
    area2 = r[0] + r[1] * r[4] - r[2] * r[3]
    return np.maximum(area2, 0.0).astype(float, copy=False), s2[..., t.start].astype(float, copy=False)


class NaturalNeighbours:
    """Sibson coordinates of query points among ``sites`` in the rectangle ``bounds``.

    ``bounds = (x0, y0, x1, y1)``; ``method`` ``"exact"`` or ``"grid"`` (``resolution``
    nodes per side, at least 2).  See the module docstring for the behaviour at the edges.
    """

    def __init__(self, sites: Sequence[Sequence[float]] | np.ndarray = (),
                 bounds: tuple[float, float, float, float] = (-1.0, -1.0, 1.0, 1.0),
                 method: Method = "exact", resolution: int = 64) -> None:
        x0, y0, x1, y1 = (float(v) for v in bounds)
        if not (np.isfinite([x0, y0, x1, y1]).all() and x1 > x0 and y1 > y0):
            raise SiteError(f"bounds must be (x0, y0, x1, y1) with x1 > x0 and y1 > y0; got {tuple(bounds)!r}")
        if method not in ("exact", "grid"):
            raise SiteError(f"method must be 'exact' or 'grid'; got {method!r}")
        if int(resolution) != resolution or resolution < 2:
            raise SiteError(f"resolution must be an integer >= 2; got {resolution!r}")
        self.bounds = (x0, y0, x1, y1)
        self.method: Method = method
        self.resolution = int(resolution)
        self._tol = REL_TOL * max(x1 - x0, y1 - y0)
        last = self.resolution - 1
        self._grid_scale = (last / (x1 - x0), last / (y1 - y0), last)
        #: Around each site the grid blends into the exact weights within this radius.
        self._refine_radius = REFINE_CELLS * max(x1 - x0, y1 - y0) / last
        self._tables = self._build(self._check(np.asarray(sites, dtype=float).reshape(-1, 2)))

    # ---- sites ---------------------------------------------------------------------------
    @property
    def sites(self) -> np.ndarray:
        """A copy of the sites, shape (n, 2)."""
        return self._tables.sites.copy()

    def __len__(self) -> int:
        return len(self._tables.sites)

    def set_sites(self, sites: Sequence[Sequence[float]] | np.ndarray) -> None:
        """Replace every site (the tables are rebuilt)."""
        self._tables = self._build(self._check(np.asarray(sites, dtype=float).reshape(-1, 2)))

    def add_site(self, x: float, y: float) -> int:
        """Add a site; returns its index (the last)."""
        self.set_sites(np.vstack([self._tables.sites, [[float(x), float(y)]]]))
        return len(self) - 1

    def move_site(self, index: int, x: float, y: float) -> None:
        """Move site ``index`` to ``(x, y)``."""
        self._index(index)
        s = self._tables.sites.copy()
        s[index] = (float(x), float(y))
        self.set_sites(s)

    def remove_site(self, index: int) -> None:
        """Remove site ``index``; later sites shift down by one."""
        self._index(index)
        self.set_sites(np.delete(self._tables.sites, index, axis=0))

    def cells(self) -> list[list[tuple[float, float]]]:
        """Each site's Voronoi cell clipped to the domain (for user interfaces and tests)."""
        return clipped_cells(self._tables.sites, self.bounds)

    # ---- queries -------------------------------------------------------------------------
    def weights(self, x: float, y: float) -> np.ndarray:
        """One weight per site for the point ``(x, y)`` (clamped into the domain)."""
        return self._query(x, y)

    def _clamped(self, x: float, y: float) -> tuple[float, float]:
        if not (x == x and y == y):  # NaN: no point of the domain
            raise SiteError(f"the query point must be finite numbers; got ({x!r}, {y!r})")
        x0, y0, x1, y1 = self.bounds
        return (x0 if x < x0 else x1 if x > x1 else float(x)), (y0 if y < y0 else y1 if y > y1 else float(y))

    def _exact_query(self, t: _Tables) -> Callable[[float, float], np.ndarray]:
        def query(x: float, y: float) -> np.ndarray:
            x, y = self._clamped(x, y)
            n = len(t.sites)
            if n == 0:
                raise SiteError("no sites: add at least one site before asking for weights")
            return np.ones(1) if n == 1 else self._exact_one(t, x, y)
        return query

    def weights_many(self, points: np.ndarray) -> np.ndarray:
        """Weights for many points at once: ``(M, 2)`` -> ``(M, n)``."""
        t = self._tables
        if len(t.sites) == 0:
            raise SiteError("no sites: add at least one site before asking for weights")
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        x0, y0, x1, y1 = self.bounds
        qx = np.clip(pts[:, 0], x0, x1)
        qy = np.clip(pts[:, 1], y0, y1)
        if t.grid is not None:
            query = self._query
            return np.array([query(a, b) for a, b in zip(qx.tolist(), qy.tolist())]).reshape(len(pts), -1)
        return self._exact_chunked(t, qx, qy)

    # ---- internals -----------------------------------------------------------------------
    def _index(self, index: int) -> None:
        n = len(self._tables.sites)
        if not (isinstance(index, (int, np.integer)) and 0 <= index < n):
            raise SiteError(f"site index must be an integer in 0..{n - 1}; got {index!r}")

    def _check(self, sites: np.ndarray) -> np.ndarray:
        x0, y0, x1, y1 = self.bounds
        if not np.isfinite(sites).all():
            raise SiteError(f"sites must be finite numbers; got {sites.tolist()!r}")
        for i, (x, y) in enumerate(sites):
            if not (x0 <= x <= x1 and y0 <= y <= y1):
                raise SiteError(f"site {i} at ({x:g}, {y:g}) is outside the domain "
                                f"x in [{x0:g}, {x1:g}], y in [{y0:g}, {y1:g}]")
        if len(sites) > 1:
            d = np.hypot(*(sites[:, None, :] - sites[None, :, :]).transpose(2, 0, 1))
            d[np.diag_indices(len(sites))] = np.inf
            i, j = (int(k) for k in np.unravel_index(np.argmin(d), d.shape))
            if d[i, j] <= self._tol:
                a, b = sorted((int(i), int(j)))
                raise SiteError(f"sites {a} and {b} coincide at ({sites[a, 0]:g}, {sites[a, 1]:g}); "
                                f"sites must be at least {self._tol:g} apart")
        return sites.copy()

    def _build(self, sites: np.ndarray) -> _Tables:
        """The tables of ``sites``, with the query that reads them (set together: a query
        running while the sites change uses one table throughout)."""
        polys = clipped_cells(sites, self.bounds) if len(sites) else []
        common = (sites, *_edge_list(polys, sites))
        t = _Tables(*common, None)
        if self.method == "grid" and len(sites):
            t = _Tables(*common, self._build_grid(t), self._near_cells(sites))
        self._query = self._grid_query(t) if t.grid is not None else self._exact_query(t)
        self.weights = self._query  # type: ignore[method-assign,assignment]  # the method's work without its call
        return t

    def _near_cells(self, sites: np.ndarray) -> dict[int, tuple[int, ...]]:
        """Grid cells within the refinement radius of a site, with those sites."""
        x0, y0, x1, y1 = self.bounds
        last = self.resolution - 1
        dx, dy = (x1 - x0) / last, (y1 - y0) / last
        rad = self._refine_radius
        near: dict[int, list[int]] = {}
        for i, (sx, sy) in enumerate(sites):
            c0, c1 = max(int((sx - rad - x0) / dx), 0), min(int((sx + rad - x0) / dx), last - 1)
            r0, r1 = max(int((sy - rad - y0) / dy), 0), min(int((sy + rad - y0) / dy), last - 1)
            for r in range(r0, r1 + 1):
                for c in range(c0, c1 + 1):
                    # distance from the site to the cell's rectangle
                    ex = max(x0 + c * dx - sx, 0.0, sx - (x0 + (c + 1) * dx))
                    ey = max(y0 + r * dy - sy, 0.0, sy - (y0 + (r + 1) * dy))
                    if ex * ex + ey * ey < rad * rad:
                        near.setdefault(r * last + c, []).append(i)
        return {k: tuple(v) for k, v in near.items()}

    def _build_grid(self, t: _Tables) -> np.ndarray:
        n_nodes = self.resolution
        x0, y0, x1, y1 = self.bounds
        gx, gy = np.meshgrid(np.linspace(x0, x1, n_nodes), np.linspace(y0, y1, n_nodes))
        if len(t.sites) == 1:
            flat = np.ones((n_nodes * n_nodes, 1))
        else:
            flat = self._exact_chunked(t, gx.ravel(), gy.ravel(), np.float32)
        w = flat.reshape(n_nodes, n_nodes, -1)          # [row = y index, col = x index, site]
        # per cell the bilinear blend a + b fx + c fy + d fx fy of its corner nodes
        w00, w01, w10, w11 = w[:-1, :-1], w[:-1, 1:], w[1:, :-1], w[1:, 1:]
        coef = np.stack([w00, w01 - w00, w10 - w00, (w11 - w10) - (w01 - w00)], axis=2)
        return np.ascontiguousarray(coef.reshape((n_nodes - 1) * (n_nodes - 1), 4, -1))

    def _grid_query(self, t: _Tables) -> Callable[[float, float], np.ndarray]:
        """A table lookup and a bilinear blend: plain floats for the cell arithmetic, one small
        dot of the four factors (a per-thread buffer) with the cell's (4, n) coefficients; the
        C query of :mod:`faced.core._grid_kernel` in front of it where it builds."""
        (x0, y0, x1, y1), (sx, sy, last) = self.bounds, self._grid_scale
        top = last - 1
        near = t.near or {}
        cells = list(t.grid if t.grid is not None else ())   # views, one per cell
        # per cell: its coefficients, or None where the query is refined near a site
        plain = [None if c in near else cell for c, cell in enumerate(cells)]
        clamped, refined = self._clamped, self._refined
        local = threading.local()                       # per thread: the four factors

        def query(x: float, y: float) -> np.ndarray:
            x, y = float(x), float(y)
            if not (x0 <= x <= x1 and y0 <= y <= y1):
                x, y = clamped(x, y)
            u = (x - x0) * sx
            v = (y - y0) * sy
            c = int(u)
            r = int(v)
            if c > top:
                c = top
            if r > top:
                r = top
            fx, fy = u - c, v - r
            try:
                buf, factors = local.factors
            except AttributeError:
                buf = array("d", (1.0, 0.0, 0.0, 0.0))
                factors = np.frombuffer(buf)
                local.factors = buf, factors
            buf[1] = fx
            buf[2] = fy
            buf[3] = fx * fy
            cell = r * last + c
            coef = plain[cell]
            if coef is not None:
                out: np.ndarray = factors.dot(coef)
                return out
            return refined(t, near[cell], x, y, factors.dot(cells[cell]))
        mask = np.array([p is not None for p in plain], dtype=bool)   # C where the table alone answers
        return accelerate(query, t.grid, mask, self.bounds, self._grid_scale) if t.grid is not None else query

    def _refined(self, t: _Tables, near: tuple[int, ...], x: float, y: float, w: np.ndarray) -> np.ndarray:
        """Near a site, blended smoothly into the exact weights (1 on the site itself)."""
        rad = self._refine_radius
        d = min(((x - t.sites[i, 0]) ** 2 + (y - t.sites[i, 1]) ** 2) ** 0.5 for i in near)
        if d < rad:
            a = 1.0 - d / rad
            a = a * a * (3.0 - 2.0 * a)
            exact = self._exact_one(t, x, y) if len(t.sites) > 1 else np.ones(1)
            w = a * exact + (1.0 - a) * w
        return w

    def _exact_chunked(self, t: _Tables, qx: np.ndarray, qy: np.ndarray,
                       dtype: type = np.float64) -> np.ndarray:
        if len(t.sites) == 1:
            return np.ones((len(qx), 1))
        out = np.empty((len(qx), len(t.sites)))
        for k in range(0, len(qx), _CHUNK):
            out[k:k + _CHUNK] = self._exact(t, qx[k:k + _CHUNK], qy[k:k + _CHUNK], dtype)
        return out

    def _exact(self, t: _Tables, qx: np.ndarray, qy: np.ndarray, dtype: type = np.float64) -> np.ndarray:
        area2, d2 = _sibson_areas(t, qx[:, None].astype(dtype), qy[:, None].astype(dtype), dtype)
        return self._normalise(area2, d2)

    def _exact_one(self, t: _Tables, x: float, y: float) -> np.ndarray:
        area2, d2 = _sibson_areas(t, x, y)
        total = area2.sum()
        k = int(np.argmin(d2))
        if d2[k] <= self._tol * self._tol or total <= 0.0:
            w = np.zeros(len(area2))
            w[k] = 1.0              # on a site: the new cell has no area
            return w
        out: np.ndarray = area2 / total
        return out

    def _normalise(self, area2: np.ndarray, d2: np.ndarray) -> np.ndarray:
        total = area2.sum(axis=1, keepdims=True)
        hit = (d2.min(axis=1) <= self._tol * self._tol) | (total[:, 0] <= 0.0)
        w = area2 / np.where(total > 0.0, total, 1.0)
        if hit.any():
            rows = np.flatnonzero(hit)
            w[rows] = 0.0
            w[rows, np.argmin(d2[rows], axis=1)] = 1.0
        return w
