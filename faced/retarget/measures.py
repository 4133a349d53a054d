"""Face measures: every landmark quantity an action unit is read from, as one vector.

Consumes a (68,) complex shape (x + iy, any position, scale and in-plane rotation) and a
rigid template (the reference face's rigid points, canonical frame: eye line along +x,
y down); emits the measures of the shape aligned to the template by the least-squares
similarity of the rigid points, in the template's units.

Two kinds of measure, prepared as matrices at import (no per-frame dictionaries):

* **distances**: ``sum(c * |z_a - z_b|)`` (the paper's Table I states, the FAPUs of
  Table II, lip thicknesses);
* **projections**: a linear combination of points projected on the template's "left"
  axis (+x, real part) or "down" axis (+y, imaginary part): corner heights, lid heights,
  the chin's sideways offset.

Only the alignment's scale and rotation matter (distances and differences do not move
with translation), so the aligned shape itself is never built.  Pure module: numpy only.
"""

from __future__ import annotations

import numpy as np

from faced.errors import SourceError
from faced.retarget import _kernel

__all__ = ["DISTANCES", "PROJECTIONS", "MEASURE_NAMES", "MEASURE_INDEX", "N_MEASURES", "RIGID",
           "Measurer", "as_complex", "measure_shape"]

#: Points that barely move with expressions: upper jaw contour, nose, eye corners.
RIGID = np.array([0, 1, 2, 14, 15, 16, 27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 39, 42, 45])

#: name -> [(coefficient, a, b)]: sum(coefficient * |p_a - p_b|)
DISTANCES: dict[str, list[tuple[float, int, int]]] = {
    # Table I states
    "mouth": [(1 / 3, 61, 67), (1 / 3, 62, 66), (1 / 3, 63, 65)],
    "smileL": [(1.0, 54, 33), (-1.0, 42, 54)],
    "smileR": [(1.0, 48, 33), (-1.0, 39, 48)],
    "sideL": [(1.0, 54, 45), (-1.0, 54, 33)],
    "sideR": [(1.0, 48, 36), (-1.0, 48, 33)],
    "browL": [(1 / 3, 22, 42), (1 / 3, 23, 47), (1 / 3, 24, 46)],
    "browR": [(1 / 3, 21, 39), (1 / 3, 20, 40), (1 / 3, 19, 41)],
    "lidL": [(0.5, 44, 46), (0.5, 43, 47)],
    "lidR": [(0.5, 38, 40), (0.5, 37, 41)],
    "innerBrow": [(0.5, 21, 39), (0.5, 22, 42)],
    "width": [(1.0, 48, 54)],
    "jaw": [(1.0, 8, 33)],
    # Table II FAPUs (measured on the rest face)
    "MSN": [(1.0, 33, 62)],
    "MW": [(1.0, 48, 54)],
    "ES": [(0.5, 36, 39), (0.5, 42, 45), (1.0, 39, 42)],
    "ENS": [(1.0, 27, 33)],
    "IRIS_L": [(1.0, 44, 46)],
    "IRIS_R": [(1.0, 37, 41)],
    # red-lip thickness (outer to inner lip line)
    "lipsL": [(1.0, 52, 63), (1.0, 56, 65)],
    "lipsR": [(1.0, 50, 61), (1.0, 58, 67)],
    "lipUpper": [(1 / 3, 50, 61), (1 / 3, 51, 62), (1 / 3, 52, 63)],
    "lipLower": [(1 / 3, 56, 65), (1 / 3, 57, 66), (1 / 3, 58, 67)],
}

_MID = [(-0.5, 51), (-0.5, 57)]          # the middle of the lips
_INNER_MID = [(-0.5, 62), (-0.5, 66)]    # the middle of the lip line
#: name -> (axis, [(coefficient, point)]): the combination projected on "left" or "down"
PROJECTIONS: dict[str, tuple[str, list[tuple[float, int]]]] = {
    "cornerL": ("down", [(1.0, 54)] + _INNER_MID),     # mouth corner below the lip line's middle
    "cornerR": ("down", [(1.0, 48)] + _INNER_MID),
    "chin": ("left", [(1.0, 8), (-1.0, 33)]),          # chin offset from the nose tip
    "lowLidL": ("down", [(0.5, 46), (0.5, 47), (-0.5, 42), (-0.5, 45)]),   # lower lid below the corners
    "lowLidR": ("down", [(0.5, 40), (0.5, 41), (-0.5, 36), (-0.5, 39)]),
    "nostrilL": ("down", [(1.0, 35), (-0.5, 39), (-0.5, 42)]),            # nostril wing below the eyes
    "nostrilR": ("down", [(1.0, 31), (-0.5, 39), (-0.5, 42)]),
    "upperLipL": ("down", [(1.0, 52), (-1.0, 35)]),    # upper lip below the nostril
    "upperLipR": ("down", [(1.0, 50), (-1.0, 31)]),
    "lowerLipL": ("down", [(1.0, 8), (-1.0, 56)]),     # chin below the lower lip
    "lowerLipR": ("down", [(1.0, 8), (-1.0, 58)]),
    "chinLip": ("down", [(1.0, 57), (-1.0, 33)]),      # lower lip below the nose tip
    "lateralL": ("left", [(1.0, 54)] + _MID),          # mouth corner beside the lips' middle
    "lateralR": ("left", [(-1.0, 48)] + [(-c, p) for c, p in _MID]),
    # the lips' midline beside the nose tip: the whole mouth moving sideways (a symmetric
    # smile, which moves the corners apart, leaves it in place)
    "mouthSide": ("left", [(0.25, 51), (0.25, 57), (0.25, 62), (0.25, 66), (-1.0, 33)]),
    # signed gaps (negative: crossed), for the plausibility checks (regions.py)
    "lidGapL": ("down", [(0.5, 46), (0.5, 47), (-0.5, 43), (-0.5, 44)]),
    "lidGapR": ("down", [(0.5, 40), (0.5, 41), (-0.5, 37), (-0.5, 38)]),
    "lipGap": ("down", [(1 / 3, 65), (1 / 3, 66), (1 / 3, 67), (-1 / 3, 61), (-1 / 3, 62), (-1 / 3, 63)]),
    # the mouth corners below the nose base: their rise against the rigid face (the stretch, round 29)
    "cornerNoseL": ("down", [(1.0, 54), (-1.0, 33)]),
    "cornerNoseR": ("down", [(1.0, 48), (-1.0, 33)]),
}

MEASURE_NAMES: tuple[str, ...] = tuple(DISTANCES) + tuple(PROJECTIONS)
MEASURE_INDEX: dict[str, int] = {n: i for i, n in enumerate(MEASURE_NAMES)}
N_MEASURES = len(MEASURE_NAMES)
N_DIST = len(DISTANCES)


def _prepare() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    pairs: list[tuple[int, int]] = []
    for terms in DISTANCES.values():
        for _, a, b in terms:
            if (a, b) not in pairs:
                pairs.append((a, b))
    coef = np.zeros((N_DIST, len(pairs)))
    for r, terms in enumerate(DISTANCES.values()):
        for c, a, b in terms:
            coef[r, pairs.index((a, b))] += c
    # one (n_pairs + n_proj, 68) difference matrix: the pairs, then the projections
    diff = np.zeros((len(pairs) + len(PROJECTIONS), 68))
    for r, (a, b) in enumerate(pairs):
        diff[r, a] += 1.0
        diff[r, b] -= 1.0
    axis = np.zeros(len(PROJECTIONS), dtype=complex)
    for k, (ax, pterms) in enumerate(PROJECTIONS.values()):
        for c, p in pterms:
            diff[len(pairs) + k, p] += c
        axis[k] = 1.0 if ax == "left" else -1.0j     # Re(w * axis): x (left) or y (down)
    return diff.astype(complex), coef, axis, np.array(pairs)


_DIFF, _COEF, _AXIS, _PAIRS = _prepare()
_NPAIRS = len(_PAIRS)
#: the centred rigid points as one product (a separate matrix: OpenBLAS multi-threads a
#: complex matrix-vector product of 4096 entries or more, and on a loaded machine its
#: threads cost milliseconds; _DIFF is 50 x 68)
_CENTRE = np.zeros((len(RIGID), 68), dtype=complex)
_CENTRE[np.arange(len(RIGID)), RIGID] = 1.0
_CENTRE[:, RIGID] -= 1.0 / len(RIGID)


def _kernel_tables() -> tuple[np.ndarray, ...]:
    """The measures as the C kernel reads them: rigid points, pairs, distance
    coefficients, and each projection's points and coefficients (sparse) and axis."""
    start, pts, coef = [0], [], []
    for row in _DIFF[_NPAIRS:].real:
        nz = np.flatnonzero(row)
        pts += nz.tolist()
        coef += row[nz].tolist()
        start.append(len(pts))
    down = [1 if ax == "down" else 0 for ax, _ in PROJECTIONS.values()]
    i64 = np.int64
    return (np.ascontiguousarray(RIGID, dtype=i64), np.ascontiguousarray(_PAIRS, dtype=i64),
            np.ascontiguousarray(_COEF), np.array(start, dtype=i64), np.array(pts, dtype=i64),
            np.array(coef), np.array(down, dtype=i64))


_KTABLES = _kernel_tables()


class Measurer:
    """Shape -> (N_MEASURES,) measures in the template's frame and units.

    ``template``: (68, 2) or (68,) complex reference face (only its rigid points are used).
    ``measure(z)`` takes a (68,) complex shape; raises SourceError when the rigid points
    coincide (a degenerate frame).
    """

    def __init__(self, template: np.ndarray, kernel: bool = True) -> None:
        t = np.asarray(template)
        z = t if t.ndim == 1 else t[:, 0] + 1j * t[:, 1]
        zr = z[RIGID]
        self._ref = zr - zr.mean()
        self.scale = 1.0           # |a| of the last frame (template units per input unit)
        self._proj = np.empty(len(PROJECTIONS), dtype=complex)      # measure()'s work buffer
        self._kern = _kernel.kernels() if kernel else None
        if self._kern is not None:          # the C kernel's buffers and their addresses
            self._kz = np.zeros(68, dtype=complex)
            self._kref = np.ascontiguousarray(self._ref, dtype=complex)
            self._kout = np.zeros(N_MEASURES)
            self._kscale = np.zeros(1)
            rigid, pairs, coef, start, pts, pc, down = _KTABLES
            self._kblock = _kernel.Block(self._kz, self._kref, rigid, len(rigid), pairs, len(pairs), coef, N_DIST,
                                         start, pts, pc, down, len(start) - 1, self._kout, self._kscale)

    @property
    def kernel(self) -> bool:
        """True when :meth:`measure` runs in the C kernel."""
        return self._kern is not None

    def _measure_c(self, z: np.ndarray) -> np.ndarray:
        np.copyto(self._kz, z)
        assert self._kern is not None
        if self._kern.measure(self._kblock.ptr):
            raise SourceError("degenerate face: all rigid landmarks coincide")
        self.scale = self._kscale.item(0)
        return self._kout.copy()

    def measure(self, z: np.ndarray) -> np.ndarray:
        if self._kern is not None:
            return self._measure_c(z)
        zc = _CENTRE @ z
        den = np.vdot(zc, zc).real
        if not den > 1e-9:
            raise SourceError("degenerate face: all rigid landmarks coincide")
        a = complex(np.vdot(zc, self._ref)) / den          # similarity z -> a z + b
        dz = _DIFF @ z
        out = np.empty(N_MEASURES)
        s = abs(a)
        self.scale = s
        np.matmul(_COEF, np.abs(dz[:_NPAIRS]), out=out[:N_DIST])
        out[:N_DIST] *= s
        proj = self._proj
        np.multiply(dz[_NPAIRS:], a * _AXIS, out=proj)
        out[N_DIST:] = proj.real
        return out


def as_complex(shape: np.ndarray) -> np.ndarray:
    """(68, 2) real or (68,) complex -> (68,) complex."""
    if shape.ndim == 1:
        return shape
    if shape.dtype == np.float64 and shape.flags.c_contiguous:
        return shape.view(np.complex128)[:, 0]
    return shape[:, 0] + 1j * shape[:, 1]


def measure_shape(shape: np.ndarray, template: np.ndarray | None = None) -> np.ndarray:
    """The measures of one shape (aligned to ``template``, default: itself)."""
    s = np.asarray(shape)
    s = as_complex(s.astype(float) if s.ndim == 2 else s)
    return Measurer(s if template is None else template).measure(s)
