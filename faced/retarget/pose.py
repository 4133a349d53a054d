"""Head pose from 68 landmarks, and head-rotation compensation (frontalisation).

Consumes (68, 2) pixel landmarks and the frame size; emits the head rotation as
(yaw, pitch, roll) degrees in faced's frame (:mod:`faced.channels`), the rotation
matrix and translation of the generic 3D face in camera coordinates, and frontalised
2D landmarks (the face seen from the front) for the AU measurement.

The pose comes from ``cv2.solvePnP`` with ``SOLVEPNP_SQPNP`` (a global solver, no initial
guess, so roll never flips by 180 degrees) refined by ``cv2.solvePnPRefineLM``, on the
rigid landmarks of :data:`FACE_MODEL`, a generic adult face written from anthropometric
averages (see :data:`FACE_MODEL`).  The camera is a pinhole with focal length ``focal``
pixels (default: the frame width, a ~53 degree horizontal field of view) and its
principal point at the frame centre.

Frames.  Model (head) frame: millimetres, +X the subject's left, +Y up, +Z out of the
face (glTF character frame).  OpenCV camera frame: +x right, +y down, +z into the scene.
A subject facing an unmirrored camera has R_cam = diag(1, -1, -1) =: R0, and the head
rotation is R_head = R0 R_cam, decomposed as Ry(yaw) Rx(-pitch) Rz(roll), the order of
:func:`faced.channels.euler_to_quat`.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from faced.channels import euler_to_quat  # the one definition, re-exported for retarget
from faced.retarget import _kernel
from faced.retarget.action_units import RIGID

__all__ = ["FACE_MODEL", "R0", "head_rotation", "euler_from_head", "euler_to_quat", "camera_matrix",
           "project", "PoseEstimate", "PoseSolver", "personal_model", "frontalise",
           "frontalise_complex"]

# ---- the generic face (mm) --------------------------------------------------------------
# Sources of the numbers (adult averages, Farkas "Anthropometry of the head and face"):
# outer eye corners (ex-ex) ~90 mm apart, inner (en-en) ~32 mm, eye fissure ~29 mm long
# and ~10 mm high with a small upward canthal tilt; eyebrows ~12-22 mm above the eye
# corners; nose from the nasion ~45 mm long, tip (pronasale) ~30 mm in front of the inner
# eye corners, nostril base width ~26 mm, subnasale ~40 mm below the eye line; upper lip
# (sn-sto) ~20 mm, mouth width (ch-ch) ~50 mm, lower face (sn-gn) ~65 mm so the chin
# (menton) is ~105 mm below the eye line; face width at the eyes ~140 mm with the cheek
# silhouette ~60 mm behind the inner eye corners.  Origin: between the inner eye corners.
_RIGHT_HALF = {
    # jaw contour, subject's right (0-7) and chin (8)
    0: (-70, -2, -62), 1: (-69, -17, -60), 2: (-67, -33, -57), 3: (-64, -49, -52),
    4: (-59, -64, -45), 5: (-51, -78, -35), 6: (-40, -90, -23), 7: (-23, -100, -8),
    8: (0, -105, 0),
    # right brow, outer (17) to inner (21)
    17: (-52, 12, -16), 18: (-44, 19, -7), 19: (-34, 22, -1), 20: (-24, 21, 3), 21: (-13, 18, 5),
    # nose bridge (27-30), nostril base (31-33)
    27: (0, 4, 10), 28: (0, -8, 16), 29: (0, -20, 22), 30: (0, -32, 30),
    31: (-13, -36, 11), 32: (-7, -39, 16), 33: (0, -40, 18),
    # right eye: outer corner 36, upper lid 37-38, inner corner 39, lower lid 40-41
    36: (-45, 2, -12), 37: (-36, 6, -6), 38: (-25, 6, -3), 39: (-16, 0, -3),
    40: (-25, -4, -3), 41: (-36, -4, -6),
    # outer lips: right corner 48, upper 49-51, lower 57-59
    48: (-25, -60, 0), 49: (-16, -54, 8), 50: (-7, -51, 13), 51: (0, -52, 14),
    57: (0, -71, 12), 58: (-8, -70, 11), 59: (-16, -66, 7),
    # inner lips: right corner 60, upper 61-62, lower 66-67 (mouth closed)
    60: (-21, -60, 2), 61: (-8, -59.5, 10), 62: (0, -59.5, 11), 66: (0, -60.5, 11), 67: (-8, -60.5, 10),
}


def _build_model() -> np.ndarray:
    from faced.retarget.action_units import MIRROR
    model = np.full((68, 3), np.nan)
    for i, xyz in _RIGHT_HALF.items():
        model[i] = xyz
    for i in range(68):
        j = MIRROR[i]
        if np.isnan(model[i, 0]) and not np.isnan(model[j, 0]):
            x, y, z = model[j]
            model[i] = (-x, y, z)
    assert np.isfinite(model).all()
    return model


#: (68, 3) generic face in the head frame (mm): +X subject's left, +Y up, +Z forward.
FACE_MODEL: np.ndarray = _build_model()

R0 = np.diag([1.0, -1.0, -1.0])   # head frame -> OpenCV camera frame for a frontal face


def head_rotation(yaw: float, pitch: float, roll: float) -> np.ndarray:
    """R_head = Ry(yaw) Rx(-pitch) Rz(roll), angles in degrees (faced's convention)."""
    a, b, c = np.radians([yaw, -pitch, roll])
    ca, sa, cb, sb, cc, sc = np.cos(a), np.sin(a), np.cos(b), np.sin(b), np.cos(c), np.sin(c)
    ry = np.array([[ca, 0, sa], [0, 1, 0], [-sa, 0, ca]])
    rx = np.array([[1, 0, 0], [0, cb, -sb], [0, sb, cb]])
    rz = np.array([[cc, -sc, 0], [sc, cc, 0], [0, 0, 1]])
    return ry @ rx @ rz


def euler_from_head(r: np.ndarray) -> tuple[float, float, float]:
    """(yaw, pitch, roll) degrees of a head rotation matrix (inverse of head_rotation)."""
    r02, r22, r12, r10, r11 = (float(v) for v in (r[0, 2], r[2, 2], r[1, 2], r[1, 0], r[1, 1]))
    b = math.asin(min(1.0, max(-1.0, -r12)))
    a = math.atan2(r02, r22)
    c = math.atan2(r10, r11)
    return math.degrees(a), -math.degrees(b), math.degrees(c)


def camera_matrix(frame_size: tuple[int, int], focal: float = 0.0) -> np.ndarray:
    """Pinhole intrinsics: focal length ``focal`` px (0: frame width), centre at the middle."""
    w, h = frame_size
    f = float(focal) if focal > 0 else float(w)
    return np.array([[f, 0, w / 2.0], [0, f, h / 2.0], [0, 0, 1.0]])


def project(model: np.ndarray, r_cam: np.ndarray, t: np.ndarray, k: np.ndarray) -> np.ndarray:
    """Project (n, 3) head-frame points with camera rotation/translation and intrinsics."""
    pc = model @ r_cam.T + t
    uv = pc @ k.T
    return uv[:, :2] / uv[:, 2:3]


def _jacobian_of_products() -> tuple[np.ndarray, np.ndarray]:
    """(16, 6) each: one point's derivatives of its u (then v) residual by the step's six
    parameters (rotation w, shift d: :meth:`PoseSolver._refine`) as combinations of the
    16 products e_i e_j (row 4i + j) of e = (1, x, y, 1/z)."""
    row = {"1": 0, "x": 1, "y": 2, "w": 3, "xx": 5, "xy": 6, "yy": 10, "xw": 7, "yw": 11}
    ju = [{"xy": -1}, {"1": 1, "xx": 1}, {"y": -1}, {"w": 1}, {}, {"xw": -1}]
    jv = [{"1": -1, "yy": -1}, {"xy": 1}, {"x": 1}, {}, {"w": 1}, {"yw": -1}]
    out = np.zeros((2, 16, 6))
    for half, terms in enumerate((ju, jv)):
        for a, combination in enumerate(terms):
            for name, c in combination.items():
                out[half, row[name], a] = c
    return out[0], out[1]


_JAC_UV = np.stack(_jacobian_of_products())      # (2, 16, 6): u, then v
_MIN = np.minimum.reduce


class PoseEstimate(NamedTuple):
    """One solved pose: ``r_cam`` (3, 3) and ``t`` (3,) take head-frame mm to camera
    mm; ``angles`` (yaw, pitch, roll) degrees; ``k`` the intrinsics used."""

    r_cam: np.ndarray
    t: np.ndarray
    angles: tuple[float, float, float]
    k: np.ndarray


class PoseSolver:
    """Landmarks (68, 2) px -> :class:`PoseEstimate` (or None when the solve fails).

    Uses cv2 (imported on construction).  ``index`` are the landmarks used (rigid ones).

    (Re)initialisation: ``SOLVEPNP_SQPNP`` then ``solvePnPRefineLM``; a solution that
    does not face the camera (the head's forward axis more than ~78 degrees away from
    the camera, which SQPNP returns on some noisy frames at large yaw and pitch) is
    replaced by an iterative solve from a frontal guess.  Tracking: while the face
    stays found, each frame refines the previous frame's pose by one Gauss-Newton step on
    the reprojection error (:meth:`_refine`, prepared arrays: within a few hundredths of a
    degree of one ``solvePnPRefineLM`` iteration, at a lower per-call cost, and it never
    flips); a refined
    pose that moved more than ``jump_deg`` is solved again from scratch.  ``reset()``
    forgets the previous pose (call it when the face is lost).
    """

    def __init__(self, focal: float = 0.0, index: np.ndarray = RIGID, lm_iterations: int = 1,
                 track: bool = True, kernel: bool = True) -> None:
        import cv2  # optional library: only this adapter-like module needs it

        self._cv2 = cv2
        self._focal = focal
        self._index = np.asarray(index)
        self.model = FACE_MODEL
        self.depth = np.ascontiguousarray(FACE_MODEL[:, 2])   # the model's z (frontalisation)
        self._obj = np.ascontiguousarray(FACE_MODEL[self._index], dtype=np.float64)
        self._k_cache: tuple[tuple[int, ...], np.ndarray] | None = None
        self._dist = np.zeros(4)
        # One LM iteration: from the SQPNP solution (or the previous frame's pose) more
        # iterations did not change the angle errors measurably (docs/retarget.md) and cost more.
        self._crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, lm_iterations, 1e-9)
        self._track = track
        self._jac = np.zeros((2, len(self._index), 6))
        self._obj_t = np.ascontiguousarray(self._obj.T)    # the rigid points as columns
        self._v = np.ones((4, len(self._index)))           # _refine's rows 1, x, y, 1/z
        self._k_seen: np.ndarray | None = None
        self._inv_f = np.ones((2, 1))
        self._centre = np.zeros((2, 1))
        self._prev: tuple[np.ndarray, np.ndarray] | None = None
        self._prev_angles = (0.0, 0.0, 0.0)
        #: a tracked pose that moves more than this (degrees) in one frame is re-solved
        self.jump_deg = 10.0
        self.initialisations = 0
        # the C kernel (faced.retarget._kernel) for the tracking step and frontalisation:
        # buffers it reads and writes, their addresses read once; None: numpy (_refine)
        in_range = self._index.ndim == 1 and bool(((self._index >= 0) & (self._index < 68)).all())
        self._kern = _kernel.kernels() if kernel and in_range else None
        if self._kern is not None:   # io: r (9), t (3) of the tracked pose, its angles; rt: another's r, t
            self._kb_pts, self._kb_io, self._kb_rt = np.zeros((68, 2)), np.zeros(15), np.zeros(12)
            self._kb_kp, self._kb_out = np.zeros(4), np.zeros(68, dtype=complex)    # kp: fx, fy, cx, cy
            self._kb_obj, self._kb_depth = self._obj_t.copy(), self.depth.copy()
            self._kb_index = np.ascontiguousarray(self._index, dtype=np.int64)
            self._kb_k: np.ndarray | None = None  # the intrinsics in _kb_kp
            self._kb_last: PoseEstimate | None = None    # the estimate whose r, t are in _kb_io
            B = _kernel.Block
            self._kb_step = B(self._kb_obj, len(self._index), self._kb_pts, self._kb_index, self._kb_kp, self._kb_io)
            self._kb_front = B(self._kb_pts, 68, self._kb_kp, self._kb_io, self._kb_depth, self._kb_out)
            self._kb_front_rt = B(self._kb_pts, 68, self._kb_kp, self._kb_rt, self._kb_depth, self._kb_out)

    @property
    def kernel(self) -> bool:
        """True when the tracking step and frontalisation run in the C kernel."""
        return self._kern is not None

    def reset(self) -> None:
        self._prev = None

    def set_model(self, model: np.ndarray, keep_track: bool = False) -> None:
        """Use another (68, 3) head-frame face (e.g. the person's own, see
        :func:`personal_model`); forgets the tracked pose unless ``keep_track`` (a small
        refinement of the same face, e.g. learned depths: the next frame refines the
        last pose instead of solving from scratch).  The solver keeps copies of the rigid
        points and the depths: after changing a model in place, set it again."""
        model = np.asarray(model, dtype=np.float64)
        if model.shape != (68, 3) or not np.isfinite(model).all():
            raise ValueError(f"a face model must be 68 finite 3D points; got {model.shape}")
        self.model = model
        self.depth = np.ascontiguousarray(model[:, 2])         # a copy: set_model again after a change
        self._obj = np.ascontiguousarray(model[self._index])
        self._obj_t = np.ascontiguousarray(self._obj.T)
        if self._kern is not None:
            self._kb_obj[:] = self._obj_t
            self._kb_depth[:] = self.depth
        if not keep_track:
            self._prev = None

    def intrinsics(self, frame_size: tuple[int, int]) -> np.ndarray:
        cache = self._k_cache
        if cache is None or cache[0] != tuple(frame_size):
            cache = self._k_cache = (tuple(frame_size), camera_matrix(frame_size, self._focal))
            self._prev = None
        return cache[1]

    def _initial(self, img: np.ndarray, k: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        cv2 = self._cv2
        self.initialisations += 1
        ok, rvec, tvec = cv2.solvePnP(self._obj, img, k, self._dist, flags=cv2.SOLVEPNP_SQPNP)
        if ok:
            rvec, tvec = cv2.solvePnPRefineLM(self._obj, img, k, self._dist, rvec, tvec, self._crit)
            r, _ = cv2.Rodrigues(rvec)
            if r[2, 2] < -0.2 and tvec[2, 0] > 0:
                return rvec, tvec
        # frontal guess: R0, distance from the apparent size of the rigid points
        spread = float(np.sqrt(((img - img.mean(axis=0)) ** 2).sum(axis=1).mean()))
        size = float(np.sqrt(((self._obj[:, :2] - self._obj[:, :2].mean(axis=0)) ** 2).sum(axis=1).mean()))
        z = k[0, 0] * size / max(spread, 1e-6)
        c = img.mean(axis=0)
        rvec = np.array([[np.pi], [0.0], [0.0]])               # Rodrigues of diag(1, -1, -1)
        tvec = np.array([[(c[0] - k[0, 2]) * z / k[0, 0]], [(c[1] - k[1, 2]) * z / k[1, 1]], [z]])
        ok, rvec, tvec = cv2.solvePnP(self._obj, img, k, self._dist, rvec, tvec, True, cv2.SOLVEPNP_ITERATIVE)
        return (rvec, tvec) if ok else None

    def _image_points(self, points: np.ndarray) -> np.ndarray:
        img = points[self._index]                      # fancy indexing: a new contiguous array
        return img if img.dtype == np.float64 else img.astype(np.float64)

    def solve(self, points: np.ndarray, frame_size: tuple[int, int]) -> PoseEstimate | None:
        k = self.intrinsics(frame_size)
        tracked = self._prev is not None
        img = None
        if self._kern is not None and k is not self._kb_k:
            self._kb_kp[:] = (k[0, 0], k[1, 1], k[0, 2], k[1, 2])
            self._kb_k = k
        if tracked and self._kern is not None and points.shape == (68, 2):
            est = self._step_c(points, k)
        else:
            img = self._image_points(points)
            est = self._solve(img, k, self._prev)
        if tracked and (est is None or _moved(est.angles, self._prev_angles) > self.jump_deg):
            # a jump (or a failed refinement): one LM step from far away is not enough
            est = self._solve(self._image_points(points) if img is None else img, k, None)
        if self._kern is not None:
            self._kb_last = est
        if est is None:
            self._prev = None
            return None
        if self._track:
            self._prev_angles = est.angles
        else:
            self._prev = None
        return est

    def _solve(self, img: np.ndarray, k: np.ndarray,
               prev: tuple[np.ndarray, np.ndarray] | None) -> PoseEstimate | None:
        cv2 = self._cv2
        if prev is not None:
            got = self._refine(img, k, prev[0], prev[1])
            if got is None:
                return None
            r_cam, t = got
        else:
            try:
                init = self._initial(img, k)
            except cv2.error:
                return None
            if init is None:
                return None
            r_cam = cv2.Rodrigues(init[0])[0]
            t = init[1].reshape(3)
        (_, _, r02), (r10, r11, r12), (_, _, r22) = r_cam.tolist()
        if not (r22 < 0 and t[2] > 0 and math.isfinite(r10 + r11 + r12 + r02)):
            return None
        self._prev = (r_cam, t)
        if self._kern is not None:                     # the C step goes on from here
            self._kb_io[:9] = r_cam.reshape(9)
            self._kb_io[9:12] = t
        # R_head = R0 R_cam negates rows 1 and 2; angles as in euler_from_head
        pitch = math.degrees(math.asin(min(1.0, max(-1.0, r12))))
        angles = (math.degrees(math.atan2(r02, -r22)), -pitch, math.degrees(math.atan2(-r10, -r11)))
        return PoseEstimate(r_cam, t, angles, k)

    def _refine(self, img: np.ndarray, k: np.ndarray, r: np.ndarray,
                t: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """One Gauss-Newton step from the pose (r, t) in normalised image coordinates
        x = (u - cx) / fx, y = (v - cy) / fy.  The step moves the camera-frame points
        P = R X + t by a small rotation w about the camera centre and a shift d,
        P <- exp([w]x) P + d, whose Jacobian per point is the pinhole's interaction matrix
        ``[[-xy, 1 + x^2, -y, 1/z, 0, -x/z], [-(1 + y^2), xy, x, 0, 1/z, -y/z]]``: each
        entry a fixed combination of the products of (1, x, y, 1/z), so the Jacobian's u
        and v halves are one (batched) matrix product with :data:`_JAC_UV`.  None if
        a point is behind the camera or the normal equations are singular."""
        cv2 = self._cv2
        if k is not self._k_seen:
            self._k_seen, self._inv_f, self._centre = k, 1.0 / k.diagonal()[:2, None], k[:2, 2:]
        p = r @ self._obj_t                    # (3, n) camera-frame points
        p += t[:, None]
        z = p[2]
        if not _MIN(z) > 1e-6:
            return None
        v = self._v                            # rows 1, x, y, 1/z (row 0 stays 1)
        iz = v[3]
        np.divide(1.0, z, out=iz)
        np.multiply(p[:2], iz, out=v[1:3])
        e = img.T - self._centre               # the observed points, normalised, less the model's
        e *= self._inv_f
        e -= v[1:3]
        products = (v[:, None] * v).reshape(16, -1).T      # (n, 16)
        np.matmul(products, _JAC_UV, out=self._jac)    # (2, n, 6): the u rows, then the v rows
        jac = self._jac.reshape(-1, 6)
        jt = jac.T
        ok, d = cv2.solve(jt @ jac, jt @ e.reshape(-1, 1), flags=cv2.DECOMP_CHOLESKY)
        if not ok:
            return None
        rot = cv2.Rodrigues(d[:3])[0]
        return rot @ r, rot @ t + d[3:, 0]

    def _step_c(self, points: np.ndarray, k: np.ndarray) -> PoseEstimate | None:
        """:meth:`_refine` and the angles of :meth:`_solve` in the C kernel, from the pose
        in ``_kb_io`` (the last one solved), which it replaces."""
        kern = self._kern
        assert kern is not None
        np.copyto(self._kb_pts, points)
        if kern.pose_step(self._kb_step.ptr):
            return None
        o = self._kb_io.copy()
        r_cam, t = o[:9].reshape(3, 3), o[9:12]
        self._prev = (r_cam, t)
        return PoseEstimate(r_cam, t, tuple(o[12:].tolist()), k)

    def frontalise(self, points: np.ndarray, est: PoseEstimate) -> np.ndarray:
        """:func:`frontalise_complex` of (68, 2) ``points`` against this solver's model
        depths (:attr:`depth`), in the C kernel when it is there."""
        kern = self._kern
        if kern is None or est.k is not self._kb_k or points.shape != (68, 2):
            return frontalise_complex(points, est, self.depth)
        block = self._kb_front
        if est is not self._kb_last:                 # not the pose in _kb_io
            self._kb_rt[:9] = est.r_cam.reshape(9)
            self._kb_rt[9:] = est.t
            block = self._kb_front_rt
        np.copyto(self._kb_pts, points)
        kern.frontalise(block.ptr)
        return self._kb_out.copy()

    def reprojection_error(self, points: np.ndarray, pose: PoseEstimate) -> float:
        """RMS pixel error of the rigid landmarks under ``pose``."""
        err = project(self._obj, pose.r_cam, pose.t, pose.k) - points[self._index]
        return float(np.sqrt((err * err).sum(axis=1).mean()))


def _moved(a: tuple[float, float, float], b: tuple[float, float, float]) -> float:
    """The largest change of one angle."""
    return max(abs(a[0] - b[0]), abs(a[1] - b[1]), abs(a[2] - b[2]))


def personal_model(neutral_shape: np.ndarray) -> np.ndarray:
    """A (68, 3) face with the person's frontal proportions and the generic depth.

    ``neutral_shape``: the neutral face's frontalised 2D shape (any similarity frame,
    y down).  It is moved onto the generic face's rigid points by the least-squares
    similarity (so it is in millimetres, head frame), and each point keeps the generic
    face's depth.  Pose and frontalisation against this model are consistent with the
    person's own face shape, which the generic face is not.
    """
    from faced.retarget.action_units import align_to

    target = FACE_MODEL[:, :2] * [1.0, -1.0]
    xy = align_to(np.asarray(neutral_shape, dtype=float), target)
    out = FACE_MODEL.copy()
    out[:, 0] = xy[:, 0]
    out[:, 1] = -xy[:, 1]
    return out


def frontalise(points: np.ndarray, pose: PoseEstimate, depth: np.ndarray = FACE_MODEL[:, 2]) -> np.ndarray:
    """The landmarks as seen from the front: (68, 2) head-frame (X, -Y) in mm.

    Each pixel's viewing ray is intersected with the plane Z = depth[i] of the head frame
    (the generic face's depth of that landmark), then expressed in head coordinates.
    Expressions move points within those planes, so distances measured on the result do
    not depend on the head rotation (up to the generic depth's error).  The y axis is
    flipped so the result is oriented like an image (y down).  Meaningful while the face
    is turned less than ~80 degrees from the camera (the pipeline's limit is lower).
    """
    z = frontalise_complex(points, pose, depth)
    return np.ascontiguousarray(z).view(np.float64).reshape(-1, 2)


def frontalise_complex(points: np.ndarray, pose: PoseEstimate, depth: np.ndarray = FACE_MODEL[:, 2]) -> np.ndarray:
    """:func:`frontalise` as complex numbers X - iY (68,), in fewer array operations."""
    (fx, _, cx), (_, fy, cy), _ = pose.k.tolist()
    ax, ay = 1.0 / fx, 1.0 / fy
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = pose.r_cam.tolist()
    t0, t1, t2 = pose.t.tolist()
    # ray in head axes: R^T [(u - cx)/fx, (v - cy)/fy, 1] = u * m0 + v * m1 + o;
    # its X and -Y parts as one complex number, its Z part separately
    mxy = np.array([complex(r00 * ax, -r01 * ax), complex(r10 * ay, -r11 * ay)])
    oxy = complex(r20 - cx * ax * r00 - cy * ay * r10, -(r21 - cx * ax * r01 - cy * ay * r11))
    mz = np.array([r02 * ax, r12 * ay])
    oz = r22 - cx * ax * r02 - cy * ay * r12
    b = complex(t0 * r00 + t1 * r10 + t2 * r20, -(t0 * r01 + t1 * r11 + t2 * r21))   # R^T t
    bz = t0 * r02 + t1 * r12 + t2 * r22
    az = points @ mz
    az += oz
    lam = depth + bz
    lam /= az
    z = points @ mxy
    z += oxy
    z *= lam
    z -= b
    return z
