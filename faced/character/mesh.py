"""Mesh helpers for the generated head: parts, triangles from grids, smooth normals.

A :class:`Part` is a piece of geometry (positions, triangles, colours) plus per-vertex
attributes the morph targets read (face angles ``theta``/``phi``, lip ``side``, jaw
weight).  :func:`merge` concatenates parts into one vertex array.  Pure numpy.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Part:
    """One piece of the head: ``pos`` (n, 3), ``tris`` (m, 3) local indices,
    ``color`` (n, 3) linear RGB, ``material`` name, and named per-vertex ``attrs``."""

    name: str
    pos: np.ndarray
    tris: np.ndarray
    material: str
    color: np.ndarray
    attrs: dict[str, np.ndarray] = field(default_factory=dict)


def quad_tris(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Triangles (a, b, c) and (a, c, d) for quads given as index arrays, counter-clockwise;
    triangles with a repeated vertex (collapsed corners) are dropped."""
    t = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    ok = (t[:, 0] != t[:, 1]) & (t[:, 1] != t[:, 2]) & (t[:, 0] != t[:, 2])
    return t[ok]


def grid_tris(index: np.ndarray, wrap: bool = False) -> np.ndarray:
    """Triangles over a (rows, cols) grid of vertex indices; row r+1 is above row r and
    column c+1 right of column c when seen from the front face.  ``wrap`` closes the
    columns into a ring."""
    idx = np.asarray(index)
    if wrap:
        idx = np.concatenate([idx, idx[:, :1]], axis=1)
    a = idx[:-1, :-1].ravel()
    b = idx[:-1, 1:].ravel()
    c = idx[1:, 1:].ravel()
    d = idx[1:, :-1].ravel()
    return quad_tris(a, b, c, d)


def vertex_normals(pos: np.ndarray, tris: np.ndarray) -> np.ndarray:
    """Area-weighted smooth vertex normals (unit length; +Y for unused vertices)."""
    p = np.asarray(pos, dtype=np.float64)
    fn = np.cross(p[tris[:, 1]] - p[tris[:, 0]], p[tris[:, 2]] - p[tris[:, 0]])
    n = np.zeros_like(p)
    for k in range(3):
        np.add.at(n, tris[:, k], fn)
    length = np.linalg.norm(n, axis=1)
    n[length < 1e-20] = (0.0, 1.0, 0.0)
    length[length < 1e-20] = 1.0
    return n / length[:, None]


def orient_outward(pos: np.ndarray, tris: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """Flip triangles whose normal points toward ``centre`` (for convex-ish parts)."""
    p = np.asarray(pos)
    fn = np.cross(p[tris[:, 1]] - p[tris[:, 0]], p[tris[:, 2]] - p[tris[:, 0]])
    mid = p[tris].mean(axis=1)
    inward = np.einsum("ij,ij->i", fn, mid - centre) < 0
    out = tris.copy()
    out[inward] = out[inward][:, ::-1]
    return out


def sphere(centre, radii, n_lon: int, n_lat: int, polar_axis: str = "y",
           lat_knots: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A UV ellipsoid: returns (pos, tris, polar angle in degrees per vertex).

    ``polar_axis`` "y" puts the poles on +-Y, "z" puts the first pole at +Z (eyes).
    ``lat_knots`` optionally gives the polar angles (degrees, 0..180 exclusive).
    """
    polar = np.asarray(lat_knots, dtype=float) if lat_knots is not None else \
        np.linspace(0, 180, n_lat + 1)[1:-1]
    lon = np.linspace(0, 360, n_lon, endpoint=False)
    P, L = np.meshgrid(np.radians(polar), np.radians(lon), indexing="ij")
    # local unit vectors: pole axis "a", ring axes "b", "c"
    s, c = np.sin(P), np.cos(P)
    ring = np.stack([s * np.cos(L), s * np.sin(L), c], axis=-1).reshape(-1, 3)
    first = np.array([[0.0, 0.0, 1.0]])
    last = np.array([[0.0, 0.0, -1.0]])
    unit = np.concatenate([first, ring, last])
    angle = np.concatenate([[0.0], np.repeat(polar, n_lon), [180.0]])
    if polar_axis == "y":
        unit = unit[:, [0, 2, 1]] * np.array([1.0, 1.0, -1.0])
    pos = np.asarray(centre) + unit * np.asarray(radii)
    rows = np.arange(1, 1 + polar.size * n_lon).reshape(polar.size, n_lon)
    top = np.zeros((1, n_lon), dtype=int)
    bottom = np.full((1, n_lon), len(pos) - 1)
    grid = np.concatenate([top, rows, bottom])
    tris = grid_tris(grid, wrap=True)
    return pos, tris, angle


def merge(parts: list[Part]) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray],
                                      dict[str, np.ndarray], dict[str, slice]]:
    """Concatenate parts: (pos, color, triangles per material, attrs, vertex slice per part).

    Attributes missing from a part are filled with NaN (floats)."""
    names = sorted({k for p in parts for k in p.attrs})
    pos: list[np.ndarray] = []
    col: list[np.ndarray] = []
    ranges: dict[str, slice] = {}
    attrs: dict[str, list[np.ndarray]] = {k: [] for k in names}
    tris: dict[str, list[np.ndarray]] = {}
    base = 0
    for p in parts:
        n = len(p.pos)
        pos.append(p.pos)
        col.append(p.color)
        tris.setdefault(p.material, []).append(p.tris + base)
        for k in names:
            attrs[k].append(p.attrs.get(k, np.full(n, np.nan)))
        ranges[p.name] = slice(base, base + n)
        base += n
    return (np.concatenate(pos), np.concatenate(col),
            {m: np.concatenate(t) for m, t in tris.items()},
            {k: np.concatenate(v) for k, v in attrs.items()}, ranges)


__all__ = ["Part", "quad_tris", "grid_tris", "vertex_normals", "orient_outward", "sphere", "merge"]
