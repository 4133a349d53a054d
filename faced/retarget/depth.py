"""The person's own landmark depths, learned while the head turns.

The head pose and the frontalisation (pose.py) need each landmark's depth; the generic face
gives one, but a real head differs by centimetres at the jaw and the nose, and that error
leaks head rotation into the action units.  :class:`DepthLearner` consumes, per face frame,
the pixel landmarks and the pose solved for them; it emits an updated (68, 3) face model whose
x, y stay the person's frontal shape and whose z are refined by Gauss-Newton on the
reprojection error, one depth per landmark of :data:`LEARNED` with the pose held fixed (alternating with the pose
solve, frame after frame):

    r_i = p_i - proj(R X_i + t),   J_i = d proj / d z_i = K' (R e_z Pz - P R_zz) / Pz^2
    A_i += sum |J_i|^2 / s^2,   B_i += sum J_i . r_i / s^2     (s = f / t_z: pixels per mm)
    z_i <- z_i + (B_i + w_i (z0_i - z_i)) / (A_i + w_i),   B_i -= A_i dz_i,   w_i = (noise / prior_i)^2

a regularised (maximum a posteriori) estimate: the kept sums A, B of every batch of frames
(B re-linearised at each new depth) against a prior at the generic depth z0 with a spread
per point (:data:`PRIOR_MM`: a few mm at the nose, eyes and lips, more at the chin), so a
depth moves far only when many turned views agree.  Frames of a frontal head carry no depth
information (J ~ 0) and change nothing; each update is clamped to ``max_step_mm``.  Pure
module: numpy, and the per-frame sums (the eyelids' too, in the same call) in the C kernel
of :mod:`._kernel` when it is built
(``kernel=False``: numpy only).
"""

from __future__ import annotations

import math

import numpy as np

from faced.retarget import _kernel

__all__ = ["DepthLearner", "LEARNED", "LIPS", "CHIN", "LIDS", "PRIOR_MM", "with_depth"]


#: Points whose depth is learned: the chin, brows, nose, eyes and lips (points on the face)
#: and the upper jaw contour (0-2, 14-16), which the pose is solved on.  The contour is a
#: silhouette that slides over the cheek as the head turns, so its depth is an effective one
#: (for the person's usual head poses) and has a wide prior (:data:`PRIOR_MM`); kept at the
#: generic depth, it biased every pose (MediaPipe's canonical face: its points 1, 2 are at
#: -41 mm against the generic -60 / -57; the lips and chin then drifted 10-15 mm back to make
#: up for it, docs/fidelity.md round 6).  The lower contour keeps the generic depth.  The lips
#: and the chin move with expressions (the chin with the jaw): they learn only from frames the
#: caller marks as a resting mouth, the eyelids only from frames marked as resting lids.
LEARNED = np.r_[0:3, 8, 14:68]
LIPS = np.arange(48, 68)
CHIN = np.array([8])
#: The eyelid points learn only from the residual along the head's own horizontal axis: a lid
#: opens and closes along the head's vertical, and the model's x, y are the person's template,
#: which may hold a closed or narrowed lid (a crying start).  At a pitched head the whole
#: residual made the fit move the lid points in depth to explain the open lid it saw, and the
#: frontalised aperture shrank by up to half (py-feat's wolfgang, frames 180-460: 0.10-0.24 of
#: the eye width against 0.24-0.37 in the image; docs/fidelity.md round 4).
LIDS = np.array([37, 38, 40, 41, 43, 44, 46, 47])


def _prior_mm() -> np.ndarray:
    """Per point, the spread (mm) of a real face's depth about the generic one's: adult
    variation is a few mm at the nose, the eye corners and the lips, more at the chin, which
    also moves with the jaw, and at the jaw contour, a silhouette.  Without a prior
    py-feat's wolfgang's nose base ended at 5 or 23.5 mm (generic 18) and her chin at -40
    (docs/fidelity.md, round 6)."""
    s = np.full(68, 5.0)
    s[27:36] = 4.0                  # nose
    s[[36, 39, 42, 45]] = 4.0      # eye corners
    s[LIDS] = 6.0                   # lids: their horizontal residual only (weak data)
    s[17:27] = 5.0                  # brows
    s[48:68] = 5.0                  # lips
    s[8] = 8.0                      # chin
    s[[0, 1, 2, 14, 15, 16]] = 10.0  # upper jaw contour: a silhouette
    return s


#: the learned depths' prior spread per point (mm), see :func:`_prior_mm`
PRIOR_MM = _prior_mm()


def with_depth(model: np.ndarray, face: np.ndarray | None) -> np.ndarray:
    """``model`` ((68, 3) mm, the personalised face at the generic depth) with the depths of
    ``face`` ((68, 3) mm, head frame: the tracker's own 3D face, MediaPipe's canonical mesh,
    ``Landmarks.extra["face_model"]``), scaled by the outer eye corners' distance and shifted
    to the generic face's mean depth over the rigid points; ``model`` itself when ``face`` is
    None.  A tracker whose points are projections of that face carries its depths: with the
    generic ones wolfgang's brows read browDown 0.3-0.4 with her eyes shut (docs/fidelity.md,
    round 8), and the depth learner's prior (its start) is then this face."""
    if face is None:
        return model
    from faced.retarget.action_units import RIGID
    from faced.retarget.pose import FACE_MODEL

    f = np.asarray(face, dtype=float)
    if f.shape != (68, 3) or not np.isfinite(f).all():
        return model
    scale = float(np.linalg.norm(FACE_MODEL[36] - FACE_MODEL[45])) / max(float(np.linalg.norm(f[36] - f[45])), 1e-9)
    z = f[:, 2] * scale
    out = np.array(model, dtype=float)
    out[:, 2] = z - z[RIGID].mean() + FACE_MODEL[RIGID, 2].mean()
    return out


class DepthLearner:
    """Refines the depths of ``model`` ((68, 3) mm, head frame) from turned views."""

    def __init__(self, model: np.ndarray, every: int = 3, damping: float = 1.0, step: float = 0.8,
                 max_step_mm: float = 4.0, max_offset_mm: float = 40.0, kernel: bool = True,
                 prior_mm: np.ndarray | float | None = PRIOR_MM, noise_mm: float = 5.0) -> None:
        self.model = np.array(model, dtype=float)
        self._z0 = self.model[:, 2].copy()
        self._a = np.zeros(68)
        self._b = np.zeros(68)
        self._frames = 0
        self._every = every
        self._damping = damping
        self._step = step
        self._max_step = max_step_mm
        self._max_offset = max_offset_mm
        self.updates = 0
        #: the regularised estimate (_map_step): per point noise^2 / prior spread^2; None
        #: (``prior_mm=None``): the unregularised step of rounds 1-5 (step, damping)
        self._prior: np.ndarray | None = None
        if prior_mm is not None:
            spread = np.broadcast_to(np.asarray(prior_mm, dtype=float), (68,))
            self._prior = (noise_mm / np.maximum(spread, 1e-6)) ** 2
        self._ga = np.zeros(68)
        self._gb = np.zeros(68)
        self._fixed = np.setdiff1d(np.arange(68), LEARNED)
        #: the eyelids' sums kept apart (at their indices; _lid_sums, or the C kernel's) and
        #: their model points, homogeneous
        self._lid_a = np.zeros(68)
        self._lid_b = np.zeros(68)
        self._lid_h = np.hstack([self.model[LIDS], np.ones((len(LIDS), 1))])
        self._kern = _kernel.kernels() if kernel else None
        if self._kern is not None:      # the C kernel's buffers, their addresses read once
            self._kpts = np.zeros((68, 2))
            self._krt = np.zeros(12)
            self._kkp = np.zeros(4)
            self._kk: np.ndarray | None = None
            group = np.zeros(68, dtype=np.int64)
            group[LIPS] |= 1
            group[CHIN] |= 2
            group[LIDS] |= 4           # the lids' own sums (the kernel computes _lid_sums' too)
            self._kgroup = group
            self._kblock = _kernel.Block(self.model, 68, self._krt, self._kkp, self._kpts, group, 0, self._a, self._b,
                                         self._lid_a, self._lid_b)

    @property
    def kernel(self) -> bool:
        return self._kern is not None

    def add(self, points: np.ndarray, r_cam: np.ndarray, t: np.ndarray, k: np.ndarray,
            mouth_at_rest: bool = True, jaw_at_rest: bool = True, lids_at_rest: bool = True) -> bool:
        """One frame: pixel landmarks (68, 2) and the pose solved against :attr:`model`.
        True when the model changed (set it on the pose solver)."""
        if self._kern is not None:
            if k is not self._kk:
                self._kkp[:] = (k[0, 0], k[1, 1], k[0, 2], k[1, 2])
                self._kk = k
            self._krt[:9] = r_cam.reshape(9)
            self._krt[9:] = t
            np.copyto(self._kpts, points)
            self._kblock.ints[6] = (0 if mouth_at_rest else 1) | (0 if jaw_at_rest else 2) | (0 if lids_at_rest else 4)
            if self._kern.depth_add(self._kblock.ptr):
                return False
        elif self._sums(points, r_cam, t, k, mouth_at_rest, jaw_at_rest):
            if lids_at_rest:
                self._lid_sums(points, r_cam, t, k)
        else:
            return False
        self._frames += 1
        if self._frames % self._every:
            return False
        self._a[LIDS] = self._lid_a[LIDS]                    # the lids' own sums (_lid_sums)
        self._b[LIDS] = self._lid_b[LIDS]
        self._lid_a[:] = 0.0
        self._lid_b[:] = 0.0
        if self._prior is None:
            dz = np.zeros(68)
            dz[LEARNED] = self._step * self._b[LEARNED] / (self._a[LEARNED] + self._damping)
        else:
            dz = self._map_step(t, k)
        np.clip(dz, -self._max_step, self._max_step, out=dz)
        z = np.clip(self.model[:, 2] + dz, self._z0 - self._max_offset, self._z0 + self._max_offset)
        if self._prior is not None:          # the kept gradient, re-linearised at the new depths
            self._gb -= self._ga * (z - self.model[:, 2])
        self._a[:] = 0.0
        self._b[:] = 0.0
        if np.abs(z - self.model[:, 2]).max() < 0.05:
            return False
        self.model[:, 2] = z
        self._lid_h[:, 2] = z[LIDS]
        self.updates += 1
        return True

    def _map_step(self, t: np.ndarray, k: np.ndarray) -> np.ndarray:
        """The regularised step (module doc): this batch's sums, in the face's millimetres
        (over the squared pixels per mm at its distance), added to the kept ones; each depth
        moves to the minimum of the kept squared residuals plus ``(z - z0)^2 w``."""
        s2 = (k[0, 0] / max(float(t[2]), 1e-6)) ** 2
        self._ga[LEARNED] += self._a[LEARNED] / s2
        self._gb[LEARNED] += self._b[LEARNED] / s2
        z = self.model[:, 2]
        w = self._prior
        assert w is not None
        dz: np.ndarray = (self._gb + w * (self._z0 - z)) / (self._ga + w)
        dz[self._fixed] = 0.0
        return dz

    def _sums(self, points: np.ndarray, r_cam: np.ndarray, t: np.ndarray, k: np.ndarray,
              mouth_at_rest: bool, jaw_at_rest: bool) -> bool:
        """The frame's |J|^2 and J . r added to the sums (numpy); False when a point is
        behind the camera (nothing added)."""
        p = self.model @ r_cam.T + t                        # camera coordinates (68, 3)
        pz = p[:, 2:]
        if not (pz > 1e-6).all():
            return False
        # u and v as the two columns of one array (the same arithmetic per element)
        f = k.diagonal()[:2]
        res = f * p[:, :2]
        res /= pz
        res += k[:2, 2]
        np.subtract(points, res, out=res)                    # observed less projected
        ez = r_cam[:, 2]                                     # d P / d z
        jac = ez[:2] * pz
        jac -= p[:, :2] * ez[2]
        jac *= f
        jac /= pz * pz                                       # (d u / d z, d v / d z) per point
        res *= jac
        jac *= jac
        a = jac[:, 0] + jac[:, 1]
        b = res[:, 0] + res[:, 1]
        if not mouth_at_rest:
            a[LIPS] = 0.0
            b[LIPS] = 0.0
        if not jaw_at_rest:
            a[CHIN] = 0.0
            b[CHIN] = 0.0
        self._a += a
        self._b += b
        return True

    def _lid_sums(self, points: np.ndarray, r_cam: np.ndarray, t: np.ndarray, k: np.ndarray) -> None:
        """This frame's sums for the eyelids (:data:`LIDS`) along the head's horizontal axis
        ``e`` in the image only, added to their own accumulators (the full sums of ``_a``,
        ``_b`` for these points are replaced by them at the update).  With ``f e`` folded
        into the projection: q = (fx e0, fy e1) . (px, py), the residual along e is
        (p_img . e) - q / pz - c . e and the Jacobian (r02 fx e0 + r12 fy e1 - r22 q / pz) / pz."""
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = r_cam.tolist()
        t0, t1, t2 = t.tolist()
        (fx, _, cx), (_, fy, cy), _ = k.tolist()
        n = math.hypot(r00, r10) or 1e-9
        e0, e1 = r00 / n, r10 / n                            # the head's x axis in the image
        f0, f1 = fx * e0, fy * e1
        w = np.array([[r00 * f0 + r10 * f1, r20], [r01 * f0 + r11 * f1, r21], [r02 * f0 + r12 * f1, r22],
                      [t0 * f0 + t1 * f1, t2]])
        p = self._lid_h @ w                                  # (q, pz) per lid point
        iz = 1.0 / p[:, 1]
        qz = p[:, 0] * iz
        j = (r02 * f0 + r12 * f1 - r22 * qz) * iz
        res = points[LIDS] @ (e0, e1) - qz - (cx * e0 + cy * e1)
        self._lid_a[LIDS] += j * j
        self._lid_b[LIDS] += res * j
