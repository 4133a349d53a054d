"""The retargeting's per-frame arithmetic as a small C library: the tracked pose's
Gauss-Newton step and its angles, frontalisation, the face measures, the depth learning's
sums, the One Euro filter, the input checks and the mapping to ARKit weights, each one
foreign call on prepared buffers instead of 5-30 numpy calls.

Built once per machine by the system's C compiler into faced's cache and loaded with
:mod:`ctypes`, like :mod:`faced.devices.trackers.ert_c`: the library is
``$XDG_CACHE_HOME/faced/retarget-KEY.so`` (default ``~/.cache``), KEY a hash of the source
and the flags; the compiler is ``$CC`` when set, else ``cc``, ``gcc`` or ``clang`` from
``PATH``.  :func:`kernels` returns None (and says why in :data:`last_error`) when there is
neither a built library nor a compiler, when the build fails, or when
``FACED_RETARGET_KERNEL=numpy`` is set; the callers (:mod:`.pose`, :mod:`.measures`,
:mod:`.depth`, :mod:`.filters`, :mod:`.checks`, :mod:`.output`) then run their numpy
code, which stays the reference (tests/retarget/test_kernel.py compares the two).  The
arithmetic is the numpy code's, per element in the same order where numpy's is fixed
(One Euro is bit-identical); sums of products (matrix products, which OpenBLAS orders
its own way) differ in the last bits.  ``-ffp-contract=off`` keeps the compiler from
fusing a multiply and an add.  Callers prepare each call's arguments once as a
:class:`Block` of addresses of buffers they own (numpy's ``.ctypes.data`` costs more
than the call, and ctypes converts each argument: one pointer is the cheapest call) and
copy the frame's values into those buffers.  The calls keep the GIL (:class:`ctypes.PyDLL`): a
release and reacquire per microsecond call would let another busy thread take it.
"""

from __future__ import annotations

import ctypes
import os
from pathlib import Path
from typing import Any

import numpy as np

from faced.native import NativeLibrary, compiler

__all__ = ["SOURCE", "FLAGS", "Block", "RetargetKernels", "kernels", "library_path", "compiler", "last_error",
           "address"]

FLAGS = ("-O2", "-shared", "-fPIC", "-std=c99", "-ffp-contract=off", "-fno-fast-math")

SOURCE = r"""
#include <math.h>
#include <stdint.h>
#include <float.h>
#include <string.h>

#define RAD2DEG (180.0 / 3.141592653589793)

/* PoseSolver._refine + the angles of PoseSolver._solve.  obj_t: (3, n) rigid model
   points as rows X, Y, Z; pts: (68, 2) pixels; index: the n rigid landmarks; kp: fx, fy,
   cx, cy; io: r (9, row-major), t (3) in, replaced by the stepped pose, then its
   (yaw, pitch, roll) degrees at io[12..14].  Returns 0, 1 (a point behind the camera),
   2 (singular normal equations), 3 (the stepped pose does not face the camera). */
static int faced_pose_step(const double *obj_t, int64_t n, const double *pts, const int64_t *index,
                    const double *kp, double *io)
{
    const double *r = io, *t = io + 9;
    double ifx = 1.0 / kp[0], ify = 1.0 / kp[1], cx = kp[2], cy = kp[3];
    double A[6][6] = {{0}}, b[6] = {0}, L[6][6] = {{0}}, d[6], w[6];
    for (int64_t i = 0; i < n; i++) {
        double X = obj_t[i], Y = obj_t[n + i], Z = obj_t[2 * n + i];
        double px = r[0] * X + r[1] * Y + r[2] * Z + t[0];
        double py = r[3] * X + r[4] * Y + r[5] * Z + t[1];
        double pz = r[6] * X + r[7] * Y + r[8] * Z + t[2];
        if (!(pz > 1e-6))
            return 1;
        double iz = 1.0 / pz, x = px * iz, y = py * iz;
        const double *q = pts + 2 * index[i];
        double eu = (q[0] - cx) * ifx - x, ev = (q[1] - cy) * ify - y;
        double ju[6] = {-(x * y), 1.0 + x * x, -y, iz, 0.0, -(x * iz)};
        double jv[6] = {-(1.0 + y * y), x * y, x, 0.0, iz, -(y * iz)};
        for (int a = 0; a < 6; a++) {
            b[a] += ju[a] * eu + jv[a] * ev;
            for (int c = 0; c <= a; c++)
                A[a][c] += ju[a] * ju[c] + jv[a] * jv[c];
        }
    }
    for (int j = 0; j < 6; j++) {              /* Cholesky: A = L L^T */
        double s = A[j][j];
        for (int k = 0; k < j; k++)
            s -= L[j][k] * L[j][k];
        if (!(s >= DBL_EPSILON))
            return 2;
        L[j][j] = sqrt(s);
        for (int i = j + 1; i < 6; i++) {
            double v = A[i][j];
            for (int k = 0; k < j; k++)
                v -= L[i][k] * L[j][k];
            L[i][j] = v / L[j][j];
        }
    }
    for (int i = 0; i < 6; i++) {              /* L w = b, L^T d = w */
        double v = b[i];
        for (int k = 0; k < i; k++)
            v -= L[i][k] * w[k];
        w[i] = v / L[i][i];
    }
    for (int i = 5; i >= 0; i--) {
        double v = w[i];
        for (int k = i + 1; k < 6; k++)
            v -= L[k][i] * d[k];
        d[i] = v / L[i][i];
    }
    /* Rodrigues of d[0..2] (OpenCV's formula) */
    double rot[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
    double theta = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    if (theta >= DBL_EPSILON) {
        double c = cos(theta), s = sin(theta), c1 = 1.0 - c, it = 1.0 / theta;
        double ux = d[0] * it, uy = d[1] * it, uz = d[2] * it;
        rot[0] = c + c1 * ux * ux;      rot[1] = c1 * ux * uy - s * uz; rot[2] = c1 * ux * uz + s * uy;
        rot[3] = c1 * ux * uy + s * uz; rot[4] = c + c1 * uy * uy;      rot[5] = c1 * uy * uz - s * ux;
        rot[6] = c1 * ux * uz - s * uy; rot[7] = c1 * uy * uz + s * ux; rot[8] = c + c1 * uz * uz;
    }
    double nr[9], nt[3];
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++)
            nr[3 * i + j] = rot[3 * i] * r[j] + rot[3 * i + 1] * r[3 + j] + rot[3 * i + 2] * r[6 + j];
        nt[i] = rot[3 * i] * t[0] + rot[3 * i + 1] * t[1] + rot[3 * i + 2] * t[2] + d[3 + i];
    }
    for (int i = 0; i < 9; i++)
        io[i] = nr[i];
    for (int i = 0; i < 3; i++)
        io[9 + i] = nt[i];
    double r02 = nr[2], r10 = nr[3], r11 = nr[4], r12 = nr[5], r22 = nr[8];
    if (!(r22 < 0 && nt[2] > 0 && isfinite(r10 + r11 + r12 + r02)))
        return 3;
    double p = asin(fmin(1.0, fmax(-1.0, r12))) * RAD2DEG;
    io[12] = atan2(r02, -r22) * RAD2DEG;
    io[13] = -p;
    io[14] = atan2(-r10, -r11) * RAD2DEG;
    return 0;
}

/* frontalise_complex: pts (n, 2) pixels, kp fx, fy, cx, cy; rt: r (9), t (3);
   depth (n); out (n) complex as (re, im) pairs. */
static void faced_frontalise(const double *pts, int64_t n, const double *kp, const double *rt,
                      const double *depth, double *out)
{
    double fx = kp[0], fy = kp[1], cx = kp[2], cy = kp[3];
    double ax = 1.0 / fx, ay = 1.0 / fy;
    double r00 = rt[0], r01 = rt[1], r02 = rt[2], r10 = rt[3], r11 = rt[4], r12 = rt[5];
    double r20 = rt[6], r21 = rt[7], r22 = rt[8], t0 = rt[9], t1 = rt[10], t2 = rt[11];
    double m0r = r00 * ax, m0i = -(r01 * ax), m1r = r10 * ay, m1i = -(r11 * ay);
    double oxr = r20 - cx * ax * r00 - cy * ay * r10, oxi = -(r21 - cx * ax * r01 - cy * ay * r11);
    double mz0 = r02 * ax, mz1 = r12 * ay;
    double oz = r22 - cx * ax * r02 - cy * ay * r12;
    double br = t0 * r00 + t1 * r10 + t2 * r20, bi = -(t0 * r01 + t1 * r11 + t2 * r21);
    double bz = t0 * r02 + t1 * r12 + t2 * r22;
    for (int64_t i = 0; i < n; i++) {
        double u = pts[2 * i], v = pts[2 * i + 1];
        double az = (u * mz0 + v * mz1) + oz;
        double lam = (depth[i] + bz) / az;
        double zr = (u * m0r + v * m1r) + oxr, zi = (u * m0i + v * m1i) + oxi;
        out[2 * i] = zr * lam - br;
        out[2 * i + 1] = zi * lam - bi;
    }
}

/* Measurer.measure: z (68) complex; ref (n_rigid) complex, the template's centred rigid
   points; rigid (n_rigid); pairs (n_pairs, 2); coef (n_dist, n_pairs); projections:
   proj_start (n_proj + 1) into proj_pt / proj_c, proj_down (1: the "down" axis, else
   "left").  out: n_dist distances then n_proj projections; out_scale: |a|.  Returns 1
   for a degenerate frame (the rigid points coincide), else 0. */
static int faced_measure(const double *z, const double *ref, const int64_t *rigid, int64_t n_rigid,
                  const int64_t *pairs, int64_t n_pairs, const double *coef, int64_t n_dist,
                  const int64_t *proj_start, const int64_t *proj_pt, const double *proj_c,
                  const int64_t *proj_down, int64_t n_proj, double *out, double *out_scale)
{
    double mr = 0.0, mi = 0.0;
    for (int64_t k = 0; k < n_rigid; k++) {
        mr += z[2 * rigid[k]];
        mi += z[2 * rigid[k] + 1];
    }
    mr /= (double)n_rigid;
    mi /= (double)n_rigid;
    double den = 0.0, ar = 0.0, ai = 0.0;
    for (int64_t k = 0; k < n_rigid; k++) {
        double cr = z[2 * rigid[k]] - mr, ci = z[2 * rigid[k] + 1] - mi;
        den += cr * cr + ci * ci;
        ar += cr * ref[2 * k] + ci * ref[2 * k + 1];     /* conj(zc) * ref */
        ai += cr * ref[2 * k + 1] - ci * ref[2 * k];
    }
    if (!(den > 1e-9))
        return 1;
    ar /= den;
    ai /= den;
    double s = hypot(ar, ai);
    *out_scale = s;
    double dist[n_pairs > 0 ? n_pairs : 1];
    for (int64_t p = 0; p < n_pairs; p++) {
        int64_t a = pairs[2 * p], b = pairs[2 * p + 1];
        dist[p] = hypot(z[2 * a] - z[2 * b], z[2 * a + 1] - z[2 * b + 1]);
    }
    for (int64_t r = 0; r < n_dist; r++) {
        double v = 0.0;
        const double *c = coef + r * n_pairs;
        for (int64_t p = 0; p < n_pairs; p++)
            v += c[p] * dist[p];
        out[r] = v * s;
    }
    for (int64_t k = 0; k < n_proj; k++) {
        double wr = 0.0, wi = 0.0;
        for (int64_t q = proj_start[k]; q < proj_start[k + 1]; q++) {
            wr += proj_c[q] * z[2 * proj_pt[q]];
            wi += proj_c[q] * z[2 * proj_pt[q] + 1];
        }
        /* Re(w a axis): left (axis 1) Re(w a); down (axis -1j) Re(w (ai - i ar)) */
        out[n_dist + k] = proj_down[k] ? wr * ai + wi * ar : wr * ar - wi * ai;
    }
    return 0;
}

/* DepthLearner.add's sums: model (n, 3) head-frame mm; rt: r (9), t (3); kp fx, fy, cx,
   cy; pts (n, 2) pixels; group (n): 1 lips, 2 chin, 4 eyelid, else 0; skip: the groups
   left out (bit 1 lips, bit 2 chin, bit 4 eyelids).  acc_a, acc_b (n): |J|^2 and J . r
   added in place; for the eyelids (group 4) instead lid_a, lid_b (n): the same sums along the head's
   horizontal axis e in the image only (DepthLearner._lid_sums: with f e folded into the
   projection, q = (fx e0, fy e1) . (px, py); residual (p_img . e) - q / pz - c . e;
   Jacobian (r02 fx e0 + r12 fy e1 - r22 q / pz) / pz).  Returns 1 (nothing added) when a
   point is behind the camera. */
static int faced_depth_add(const double *model, int64_t n, const double *rt, const double *kp,
                    const double *pts, const int64_t *group, int64_t skip, double *acc_a, double *acc_b,
                    double *lid_a, double *lid_b)
{
    const double *r = rt, *t = rt + 9;
    double fx = kp[0], fy = kp[1], cx = kp[2], cy = kp[3];
    for (int64_t i = 0; i < n; i++) {
        const double *m = model + 3 * i;
        double pz = m[0] * r[6] + m[1] * r[7] + m[2] * r[8] + t[2];
        if (!(pz > 1e-6))
            return 1;
    }
    double en = hypot(r[0], r[3]);
    if (en == 0.0)
        en = 1e-9;
    double e0 = r[0] / en, e1 = r[3] / en, f0 = fx * e0, f1 = fy * e1;
    double w0 = r[0] * f0 + r[3] * f1, w1 = r[1] * f0 + r[4] * f1, w2 = r[2] * f0 + r[5] * f1;
    double w3 = t[0] * f0 + t[1] * f1, ce = cx * e0 + cy * e1;
    for (int64_t i = 0; i < n; i++) {
        const double *m = model + 3 * i;
        if (group[i] & skip)
            continue;
        if (group[i] & 4) {
            double q = m[0] * w0 + m[1] * w1 + m[2] * w2 + w3;
            double iz = 1.0 / (m[0] * r[6] + m[1] * r[7] + m[2] * r[8] + t[2]);
            double qz = q * iz;
            double j = (w2 - r[8] * qz) * iz;
            double res = pts[2 * i] * e0 + pts[2 * i + 1] * e1 - qz - ce;
            lid_a[i] += j * j;
            lid_b[i] += res * j;
            continue;
        }
        double px = m[0] * r[0] + m[1] * r[1] + m[2] * r[2] + t[0];
        double py = m[0] * r[3] + m[1] * r[4] + m[2] * r[5] + t[1];
        double pz = m[0] * r[6] + m[1] * r[7] + m[2] * r[8] + t[2];
        double ru = pts[2 * i] - (fx * px / pz + cx), rv = pts[2 * i + 1] - (fy * py / pz + cy);
        double pz2 = pz * pz;
        double ju = (r[2] * pz - px * r[8]) * fx / pz2, jv = (r[5] * pz - py * r[8]) * fy / pz2;
        acc_a[i] += ju * ju + jv * jv;
        acc_b[i] += ru * ju + rv * jv;
    }
    return 0;
}

/* input_causes' point checks: pts (n, 2) finite pixels, prev the previous frame's (or
   NULL); frame w x h.  Bit 2: the same bytes as prev (frozen); bit 4: a point within 2 px
   of the border or outside. */
static int64_t faced_inspect(const double *pts, const double *prev, int64_t n, double w, double h)
{
    int64_t flags = 0;
    if (prev && memcmp(pts, prev, sizeof(double) * 2 * n) == 0)
        flags |= 2;
    double xe = w - 3.0, ye = h - 3.0;
    for (int64_t i = 0; i < n; i++) {
        double x = pts[2 * i], y = pts[2 * i + 1];
        if (x < 2 || y < 2 || x - xe > 0 || y - ye > 0) {
            flags |= 4;
            break;
        }
    }
    return flags;
}

/* ResultBuilder's mapping: mapped (n_out) = clip(M x + bias, lo, hi), then (strength
   not 1) faded linearly towards the rest, clip(bias, lo, hi): a weight clipped at 1 fades
   from 1, not from the unclipped sum; arkit[idx[o]] = mapped[o]. */
static void faced_output_map(const double *x, double strength, const double *M, int64_t n_out, int64_t n_in,
                      const double *bias, double lo, double hi, const int64_t *idx, double *mapped,
                      double *arkit)
{
    for (int64_t o = 0; o < n_out; o++) {
        const double *row = M + o * n_in;
        double v = 0.0;
        for (int64_t j = 0; j < n_in; j++)
            v += row[j] * x[j];
        v += bias[o];
        v = v < lo ? lo : v;             /* np.maximum, then np.minimum */
        v = v > hi ? hi : v;
        if (strength != 1.0) {
            double r = bias[o] < lo ? lo : bias[o];
            r = r > hi ? hi : r;
            v = r + strength * (v - r);
        }
        mapped[o] = v;
        arkit[idx[o]] = v;
    }
}

/* OneEuro.__call__ for finite input: x (n) in; state x_hat (n) and dx_hat (n) updated
   in place; tau_d: n values, or one (n_tau 1). */
static void faced_one_euro(int64_t n, const double *x, double *x_hat, double *dx_hat,
                    const double *beta, const double *min_cutoff, const double *tau_d, int64_t n_tau,
                    double tau_min, double dt)
{
    for (int64_t i = 0; i < n; i++) {
        double td = tau_d[n_tau > 1 ? i : 0];
        double a_d = 1.0 / (1.0 + td / dt);
        double diff = x[i] - x_hat[i];
        double dxh = dx_hat[i] * (1.0 - a_d) + diff * (a_d / dt);
        dx_hat[i] = dxh;
        double c = fabs(dxh) * beta[i] + min_cutoff[i];
        double a = c / (c + tau_min / dt);
        x_hat[i] = a * diff + x_hat[i];
    }
}
/* The exported calls: one argument, a block of int64 (addresses and counts, doubles
   through an address), so that a ctypes call converts one pointer. */
#define P(T, i) ((T)(intptr_t)c[i])
int faced_pose_step_c(const int64_t *c)
{
    return faced_pose_step(P(const double *, 0), c[1], P(const double *, 2), P(const int64_t *, 3),
                           P(const double *, 4), P(double *, 5));
}
void faced_frontalise_c(const int64_t *c)
{
    faced_frontalise(P(const double *, 0), c[1], P(const double *, 2), P(const double *, 3),
                     P(const double *, 4), P(double *, 5));
}
int faced_measure_c(const int64_t *c)
{
    return faced_measure(P(const double *, 0), P(const double *, 1), P(const int64_t *, 2), c[3],
                         P(const int64_t *, 4), c[5], P(const double *, 6), c[7], P(const int64_t *, 8),
                         P(const int64_t *, 9), P(const double *, 10), P(const int64_t *, 11), c[12],
                         P(double *, 13), P(double *, 14));
}
int faced_depth_add_c(const int64_t *c)
{
    return faced_depth_add(P(const double *, 0), c[1], P(const double *, 2), P(const double *, 3),
                           P(const double *, 4), P(const int64_t *, 5), c[6], P(double *, 7), P(double *, 8),
                           P(double *, 9), P(double *, 10));
}
int64_t faced_inspect_c(const int64_t *c)
{
    const double *wh = P(const double *, 3);
    return faced_inspect(P(const double *, 0), P(const double *, 1), c[2], wh[0], wh[1]);
}
void faced_output_map_c(const int64_t *c)
{
    const double *sc = P(const double *, 1);       /* strength, lo, hi */
    faced_output_map(P(const double *, 0), sc[0], P(const double *, 2), c[3], c[4], P(const double *, 5),
                     sc[1], sc[2], P(const int64_t *, 6), P(double *, 7), P(double *, 8));
}
void faced_one_euro_c(const int64_t *c)
{
    const double *sc = P(const double *, 8);       /* tau_min, dt */
    faced_one_euro(c[0], P(const double *, 1), P(double *, 2), P(double *, 3), P(const double *, 4),
                   P(const double *, 5), P(const double *, 6), c[7], sc[0], sc[1]);
}
"""

def address(array: Any) -> int:
    """The data address of a C-contiguous array (read once; keep the array alive)."""
    if not array.flags.c_contiguous:
        raise ValueError("the kernel needs C-contiguous arrays")
    return int(array.ctypes.data)


class Block:
    """The argument block of one kernel call: ``items`` are ints or C-contiguous arrays
    (their addresses); ``ints`` the int64 block (write an item to change that argument),
    ``ptr`` what the call takes.  The arrays are kept alive with the block."""

    def __init__(self, *items: Any) -> None:
        self.keep = [v for v in items if not isinstance(v, int)]
        self.ints = np.array([v if isinstance(v, int) else address(v) for v in items], dtype=np.int64)
        self.ptr = ctypes.c_void_p(address(self.ints))


class RetargetKernels:
    """The library's calls, each taking one :class:`Block`'s ``ptr``."""

    def __init__(self, path: Path) -> None:
        lib = ctypes.PyDLL(os.fspath(path))       # holds the GIL: microseconds, no thread switch

        def bind(name: str, restype: Any) -> Any:
            fn = getattr(lib, f"faced_{name}_c")
            fn.argtypes = [ctypes.c_void_p]
            fn.restype = restype
            return fn

        i, i64 = ctypes.c_int, ctypes.c_int64
        self.pose_step = bind("pose_step", i)
        self.frontalise = bind("frontalise", None)
        self.measure = bind("measure", i)
        self.depth_add = bind("depth_add", i)
        self.inspect = bind("inspect", i64)
        self.output_map = bind("output_map", None)
        self.one_euro = bind("one_euro", None)
        self.path = path


def kernels() -> RetargetKernels | None:
    """The C kernels (built on first use, once per machine), or None with
    :data:`last_error` saying why; None also when ``FACED_RETARGET_KERNEL=numpy``."""
    global last_error
    if os.environ.get("FACED_RETARGET_KERNEL", "").lower() == "numpy":
        last_error = "FACED_RETARGET_KERNEL=numpy"
        return None
    lib = _LIBRARY.get()
    last_error = _LIBRARY.last_error
    return lib


_LIBRARY = NativeLibrary("retarget", SOURCE, FLAGS, RetargetKernels)
last_error = ""
library_path = _LIBRARY.path
