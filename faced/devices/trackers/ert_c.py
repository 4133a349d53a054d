"""The 68-point fit of :mod:`.ert` as a small C library: built once per machine by the
system's C compiler into faced's cache, loaded with :mod:`ctypes` (no numba at start-up).

Why: numba's import and the loading of its cached code cost ~0.5 s of CPU in every
process (about half of ``faced process``'s start-up), and this loop, with the leaf rows
of the next trees prefetched and the tree walk free of branches, fits ~1.8x faster than
the numba one here.  The arithmetic is the numba loop's and dlib's: float32 shape and
features, float64 transform to pixels, leaf vectors added tree after tree, points
rounded with ``floor(x + 0.5)``; ``-ffp-contract=off`` keeps the compiler from fusing a
multiply and an add (which rounds once instead of twice).  Identical landmarks are
tested against dlib's fit (tests/devices/trackers/test_dlib.py).

The library is ``$XDG_CACHE_HOME/faced/ert-KEY.so`` (default ``~/.cache``), KEY a hash of
the source and the flags; the compiler is ``$CC`` when set, else ``cc``, ``gcc`` or
``clang`` from ``PATH``.  :func:`kernels` returns None (and says why in
:data:`last_error`) when there is neither a built library nor a compiler, or the build
fails; :mod:`.ert` then uses numba.  The call releases the GIL (ctypes does for every
foreign call).  Adapter module: the standard library and numpy.
"""

from __future__ import annotations

import ctypes
import os
from pathlib import Path
from typing import Any

import numpy as np

from faced.native import NativeLibrary, compiler

__all__ = ["CKernels", "SOURCE", "compiler", "kernels", "library_path", "last_error"]

FLAGS = ("-O3", "-shared", "-fPIC", "-std=c99", "-ffp-contract=off", "-fno-fast-math")

SOURCE = r"""
#include <stdint.h>
#include <math.h>
#include <string.h>

/* dlib's shape_predictor in the box (left, top, right, bottom) (dlib's inclusive
   rectangle) of the grey image, its stages begin to end - 1 (from the initial shape
   when begin is 0, else from state: the shape after the first begin stages); pixel
   (x, y) is gray[y * stride + x * xstep] (xstep -1 with gray at the last column of row
   0: the image flipped left-right, read in place).  The whole-pixel points go to out
   (n_coord doubles); with snap, also the points after the first snap_at stages; with
   state, the shape after the last stage run. */
static inline __attribute__((always_inline))
int ert_fit(const uint8_t *gray, int64_t h, int64_t w, int64_t stride, int64_t xstep,
                  double left, double top, double right, double bottom,
                  const float *initial, int64_t n_coord, const int32_t *anchor,
                  const float *deltas, const int32_t *idx1, const int32_t *idx2,
                  const float *thresh, const float *restrict leaves,
                  int64_t begin, int64_t n_casc, int64_t n_trees, int64_t n_split, int64_t n_feat,
                  float *state, int64_t snap_at, double *snap, double *out)
{
    const int64_t ahead = 8;            /* trees whose leaf rows are prefetched ahead */
    int64_t n_pts = n_coord / 2, n_leaf = n_split + 1, row_bytes = n_coord * 4;
    float shape[n_coord], feats[n_feat];
    int32_t leaf_of[n_trees];
    double sx = right - left, sy = bottom - top, mx = 0.0, my = 0.0, ref_norm = 0.0;
    memcpy(shape, begin > 0 && state ? state : initial, sizeof(float) * n_coord);
    for (int64_t p = 0; p < n_pts; p++) { mx += initial[2 * p]; my += initial[2 * p + 1]; }
    mx /= n_pts;
    my /= n_pts;
    for (int64_t p = 0; p < n_pts; p++) {
        double dx = initial[2 * p] - mx, dy = initial[2 * p + 1] - my;
        ref_norm += dx * dx + dy * dy;
    }
    for (int64_t c = begin; c < n_casc; c++) {
        /* the similarity (scale, rotation) taking the reference shape onto the current one */
        double cx = 0.0, cy = 0.0, sa = 0.0, sb = 0.0;
        for (int64_t p = 0; p < n_pts; p++) { cx += shape[2 * p]; cy += shape[2 * p + 1]; }
        cx /= n_pts;
        cy /= n_pts;
        for (int64_t p = 0; p < n_pts; p++) {
            double rx = initial[2 * p] - mx, ry = initial[2 * p + 1] - my;
            double ux = shape[2 * p] - cx, uy = shape[2 * p + 1] - cy;
            sa += rx * ux + ry * uy;
            sb += rx * uy - ry * ux;
        }
        float a = (float)(sa / ref_norm), b = (float)(sb / ref_norm);
        const int32_t *anc = anchor + c * n_feat;
        const float *del = deltas + c * n_feat * 2;
        for (int64_t f = 0; f < n_feat; f++) {
            float dx = del[2 * f], dy = del[2 * f + 1];
            int64_t k = 2 * (int64_t)anc[f];
            float px = a * dx - b * dy + shape[k];
            float py = b * dx + a * dy + shape[k + 1];
            double x = floor(left + (double)px * sx + 0.5);
            double y = floor(top + (double)py * sy + 0.5);
            feats[f] = (0 <= x && x < w && 0 <= y && y < h)
                       ? (float)gray[(int64_t)y * stride + (int64_t)x * xstep] : 0.0f;
        }
        const int64_t base = c * n_trees * n_split;
        const float *lv = leaves + c * n_trees * n_leaf * n_coord;
        for (int64_t t = 0; t < n_trees; t++) {       /* walk every tree: its leaf */
            const int32_t *i1 = idx1 + base + t * n_split, *i2 = idx2 + base + t * n_split;
            const float *th = thresh + base + t * n_split;
            int64_t node = 0;
            while (node < n_split)                     /* left child when the difference is above */
                node = 2 * node + 2 - (int64_t)(feats[i1[node]] - feats[i2[node]] > th[node]);
            leaf_of[t] = (int32_t)(node - n_split);
        }
        for (int64_t t = 0; t < n_trees; t++) {       /* add the leaves in tree order */
            if (t + ahead < n_trees) {
                const char *next = (const char *)(lv + ((t + ahead) * n_leaf + leaf_of[t + ahead]) * n_coord);
                for (int64_t q = 0; q < row_bytes; q += 64)
                    __builtin_prefetch(next + q);
            }
            const float *restrict leaf = lv + (t * n_leaf + leaf_of[t]) * n_coord;
            for (int64_t k = 0; k < n_coord; k++)
                shape[k] += leaf[k];
        }
        if (snap && c + 1 == snap_at)
            for (int64_t p = 0; p < n_pts; p++) {
                snap[2 * p] = floor(left + (double)shape[2 * p] * sx + 0.5);
                snap[2 * p + 1] = floor(top + (double)shape[2 * p + 1] * sy + 0.5);
            }
    }
    if (state)
        memcpy(state, shape, sizeof(float) * n_coord);
    for (int64_t p = 0; p < n_pts; p++) {
        out[2 * p] = floor(left + (double)shape[2 * p] * sx + 0.5);
        out[2 * p + 1] = floor(top + (double)shape[2 * p + 1] * sy + 0.5);
    }
    return 0;
}

/* dlib's shape_predictor in the box (left, top, right, bottom) (dlib's inclusive
   rectangle) of the grey image; the whole-pixel points go to out (n_coord doubles). */
int faced_ert_fit(const uint8_t *gray, int64_t h, int64_t w, int64_t stride,
                  double left, double top, double right, double bottom,
                  const float *initial, int64_t n_coord, const int32_t *anchor,
                  const float *deltas, const int32_t *idx1, const int32_t *idx2,
                  const float *thresh, const float *restrict leaves,
                  int64_t n_casc, int64_t n_trees, int64_t n_split, int64_t n_feat,
                  double *out)
{
    return ert_fit(gray, h, w, stride, 1, left, top, right, bottom, initial, n_coord, anchor, deltas,
                   idx1, idx2, thresh, leaves, 0, n_casc, n_trees, n_split, n_feat, NULL, -1, NULL, out);
}

/* The same fit with the column step xstep (1, or -1 for the mirrored image read in
   place), only the stages begin to end - 1 (state: the shape in and out; NULL with
   begin 0), and the points after snap_at stages in snap. */
int faced_ert_fit_ex(const uint8_t *gray, int64_t h, int64_t w, int64_t stride, int64_t xstep,
                     double left, double top, double right, double bottom,
                     const float *initial, int64_t n_coord, const int32_t *anchor,
                     const float *deltas, const int32_t *idx1, const int32_t *idx2,
                     const float *thresh, const float *restrict leaves,
                     int64_t begin, int64_t end, int64_t n_trees, int64_t n_split, int64_t n_feat,
                     float *state, int64_t snap_at, double *snap, double *out)
{
    return ert_fit(gray, h, w, stride, xstep, left, top, right, bottom, initial, n_coord, anchor, deltas,
                   idx1, idx2, thresh, leaves, begin, end, n_trees, n_split, n_feat, state, snap_at, snap, out);
}

/* The integers of a dlib serialisation stream (a control byte: low nibble the byte
   count, bit 7 the sign; then little-endian bytes).  out NULL: count only.  Returns the
   count, or -1 - offset of a malformed integer. */
int64_t faced_ert_tokens(const uint8_t *b, int64_t n, int64_t *out)
{
    int64_t i = 0, j = 0;
    while (i < n) {
        int64_t k = b[i] & 15;
        if (k > 8 || i + 1 + k > n)
            return -1 - i;
        if (out) {
            uint64_t v = 0;
            for (int64_t q = 0; q < k; q++)
                v |= (uint64_t)b[i + 1 + q] << (8 * q);
            out[j] = (b[i] & 0x80) ? -(int64_t)v : (int64_t)v;
        }
        j++;
        i += 1 + k;
    }
    return j;
}
"""

class CKernels:
    """The two functions of the built library, with numpy-array wrappers."""

    def __init__(self, path: Path) -> None:
        lib = ctypes.CDLL(os.fspath(path))
        P, I, D = ctypes.c_void_p, ctypes.c_int64, ctypes.c_double
        self._fit = lib.faced_ert_fit
        self._fit.argtypes = [P, I, I, I, D, D, D, D, P, I, P, P, P, P, P, P, I, I, I, I, P]
        self._fit.restype = ctypes.c_int
        self._fit_ex = lib.faced_ert_fit_ex
        self._fit_ex.argtypes = [P, I, I, I, I, D, D, D, D, P, I, P, P, P, P, P, P, I, I, I, I, I, P, I, P, P]
        self._fit_ex.restype = ctypes.c_int
        self._tokens = lib.faced_ert_tokens
        self._tokens.argtypes = [P, I, P]
        self._tokens.restype = ctypes.c_int64
        self.path = path

    def tokens(self, data: np.ndarray) -> tuple[np.ndarray, int]:
        """(every integer of the stream, bytes consumed) as ``ert._tokens_py`` returns them."""
        b = np.ascontiguousarray(data, np.uint8)
        n = self._tokens(b.ctypes.data, b.size, None)
        if n < 0:
            return np.empty(0, np.int64), int(n)
        out = np.empty(n, np.int64)
        self._tokens(b.ctypes.data, b.size, out.ctypes.data)
        return out, b.size

    def bind(self, m: Any) -> Any:
        """A fit function for the arrays of the shape model ``m`` (C-contiguous; they must
        outlive the function, as the model holds them): ``fit(gray, l, t, r, b, out)``."""
        nc, nt, ns = m.idx1.shape
        consts = (m.initial.ctypes.data, m.initial.size, m.anchor.ctypes.data, m.deltas.ctypes.data,
                  m.idx1.ctypes.data, m.idx2.ctypes.data, m.thresh.ctypes.data, m.leaves.ctypes.data,
                  nc, nt, ns, m.anchor.shape[1])
        call = self._fit

        def fit(gray: np.ndarray, left: float, top: float, right: float, bottom: float, out: np.ndarray) -> None:
            if gray.dtype != np.uint8 or gray.ndim != 2 or gray.strides[1] != 1:
                raise ValueError("the fit needs a 2-D uint8 grey image with contiguous rows")
            h, w = gray.shape
            call(gray.ctypes.data, h, w, gray.strides[0], left, top, right, bottom, *consts, out.ctypes.data)
        return fit

    def bind_staged(self, m: Any) -> Any:
        """The model's ``fit_staged(gray, rect, end, snap_at=0, begin=0, state=None)``:
        (the points after stages ``begin`` to ``end - 1``, after the first ``snap_at`` when
        ``begin`` < ``snap_at`` < ``end`` else None), as ``m.fit`` gives them (all stages:
        its points, bit for bit).  ``state`` (float32, ``m.initial``'s size): the shape
        after ``begin`` stages in, after ``end`` out (a stopped fit goes on).  ``gray`` may
        be a left-right flipped view (``img[:, ::-1]``), read in place: no copy."""
        nc, nt, ns = m.idx1.shape
        head = (m.initial.ctypes.data, m.initial.size, m.anchor.ctypes.data, m.deltas.ctypes.data,
                m.idx1.ctypes.data, m.idx2.ctypes.data, m.thresh.ctypes.data, m.leaves.ctypes.data)
        tail = (nt, ns, m.anchor.shape[1])
        n_coord, n_pts = m.initial.size, m.initial.size // 2
        call = self._fit_ex

        def fit_staged(gray: np.ndarray, rect: tuple[int, int, int, int], end: int, snap_at: int = 0,
                       begin: int = 0, state: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray | None]:
            if gray.dtype != np.uint8 or gray.ndim != 2 or gray.strides[1] not in (1, -1):
                raise ValueError("the fit needs a 2-D uint8 grey image with contiguous or reversed rows")
            if not 0 <= begin < end <= nc:
                raise ValueError(f"stages {begin}-{end}: allowed 0 <= begin < end <= {nc}")
            if state is not None and (state.dtype != np.float32 or state.size != n_coord
                                      or not state.flags.c_contiguous):
                raise ValueError(f"state: a C-contiguous float32 array of {n_coord} values")
            if begin > 0 and state is None:
                raise ValueError("a fit from a later stage needs the state of the stages before")
            out = np.empty((n_pts, 2), np.float64)
            snap = np.empty((n_pts, 2), np.float64) if begin < snap_at < end else None
            h, w = gray.shape
            left, top, right, bottom = (float(v) for v in rect)
            call(gray.ctypes.data, h, w, gray.strides[0], gray.strides[1], left, top, right, bottom, *head,
                 begin, end, *tail, None if state is None else state.ctypes.data, snap_at,
                 None if snap is None else snap.ctypes.data, out.ctypes.data)
            return out, snap
        return fit_staged


def kernels() -> CKernels | None:
    """The C kernels (built on first use, once per machine), or None with
    :data:`last_error` saying why (no compiler, a failed build or load)."""
    global last_error
    lib = _LIBRARY.get()
    last_error = _LIBRARY.last_error
    return lib


_LIBRARY = NativeLibrary("ert", SOURCE, FLAGS, CKernels)
last_error = ""
library_path = _LIBRARY.path
