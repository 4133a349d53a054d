"""The head's other parts: eyeballs, eyelids, brows, teeth, tongue, mouth cavity, neck.

Each builder returns a :class:`Part` in the head's frame (metres; +Y up, +Z out of the
face, +X the character's left).  Eyelids are parametric shells around each eyeball;
:func:`lid_positions` re-evaluates them for other lid openings so morph targets are
exact lid poses.  Pure numpy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from faced.character import skin as sk
from faced.character.mesh import Part, grid_tris, orient_outward, quad_tris, sphere

EYE_RADIUS = 0.0125
WHITE = np.array([1.0, 1.0, 1.0])


def eye_centre(side: float) -> np.ndarray:
    """Centre of the left (side=+1) or right (side=-1) eyeball."""
    p, n = sk.surface(np.array([side * sk.THETA_EYE]), np.array([sk.PHI_EYE]))
    c = p[0] - np.array([0.0, 0.0, 1.0]) * 0.0052
    c[0] = side * abs(c[0]) * 0.97
    return c


def mouth_front() -> np.ndarray:
    """The skin point on the mouth line at the centre of the lips."""
    return sk.surface(np.array([0.0]), np.array([sk.PHI_MOUTH]))[0][0]


# ---------------------------------------------------------------- eyes
def eyeball() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """An eyeball at the origin looking along +Z, split into sclera / iris / pupil:
    {material: (pos, tris)} sharing nothing (each primitive is self-contained)."""
    knots = np.concatenate([np.linspace(2, 11, 4), np.linspace(13, 30, 6), np.linspace(34, 178, 30)])
    pos, tris, angle = sphere((0, 0, 0), (EYE_RADIUS,) * 3, 40, 0, polar_axis="z", lat_knots=knots)
    # the cornea bulges a little over the iris
    bulge = 1.0 + 0.05 * np.clip(1 - angle / 32.0, 0, 1) ** 1.5
    pos = pos * bulge[:, None]
    tris = orient_outward(pos, tris, np.zeros(3))
    tri_angle = angle[tris].max(axis=1)
    out = {}
    for mat, lo, hi in (("pupil", -1, 11.5), ("iris", 11.5, 31.0), ("sclera", 31.0, 181)):
        sel = tris[(tri_angle > lo) & (tri_angle <= hi)]
        used = np.unique(sel)
        remap = np.full(len(pos), -1)
        remap[used] = np.arange(used.size)
        out[mat] = (pos[used], remap[sel])
    return out


# ---------------------------------------------------------------- lids
@dataclass(frozen=True)
class LidPose:
    """Lid margin elevations (degrees above the eye's axis, at the middle of the lid)
    and a horizontal shift (degrees, + toward +X)."""

    upper: float = 24.0
    lower: float = -26.0
    shift: float = 0.0


OPEN = LidPose()
N_ALPHA, N_ROWS = 29, 9
UPPER_R, LOWER_R = 1.14, 1.10


def _lid_rows(upper: bool) -> np.ndarray:
    return np.linspace(0, 1, N_ROWS)


def lid_positions(centre: np.ndarray, pose: LidPose) -> np.ndarray:
    """Positions of both lids of one eye (upper lid first), rows x columns flattened."""
    alpha = np.linspace(-72, 72, N_ALPHA)
    out = []
    for upper in (True, False):
        t = _lid_rows(upper)
        A, T = np.meshgrid(alpha, t, indexing="ij")
        curve = (A / 72.0) ** 2
        if upper:
            margin = pose.upper - 15.0 * curve * (1 - np.clip((24 - pose.upper) / 48, 0, 1) * 0.7)
            top = 78.0
            r_out = UPPER_R
        else:
            margin = pose.lower + 12.0 * curve
            top = -78.0
            r_out = LOWER_R
        beta = top + (margin - top) * T
        radius = np.where(T < 0.86, r_out, r_out + (1.015 - r_out) * (T - 0.86) / 0.14)
        radius = radius * EYE_RADIUS
        a = np.radians(A + pose.shift * (1 - np.abs(A) / 72.0 * 0.5))
        b = np.radians(beta)
        p = np.stack([np.cos(b) * np.sin(a), np.sin(b), np.cos(b) * np.cos(a)], axis=-1)
        out.append((p * radius[..., None]).reshape(-1, 3))
    return centre + np.concatenate(out)


def lids(side: float) -> Part:
    c = eye_centre(side)
    pos = lid_positions(c, OPEN)
    per = N_ALPHA * N_ROWS
    idx = np.arange(per).reshape(N_ALPHA, N_ROWS).T       # rows = t, cols = alpha
    tris = np.concatenate([grid_tris(idx), grid_tris(idx + per)])
    tris = orient_outward(pos, tris, c)
    t = np.tile(np.repeat(_lid_rows(True)[None, :], N_ALPHA, 0).ravel(), 2)
    color = np.repeat(sk.SKIN[None, :] * 0.93, len(pos), 0)
    lash = np.clip((t - 0.84) / 0.1, 0, 1)[:, None]
    color = color + (np.array([0.05, 0.03, 0.025]) - color) * lash
    th = np.degrees(np.arctan2(pos[:, 0], pos[:, 2]))
    ph = np.degrees(np.arcsin(pos[:, 1] / np.linalg.norm(pos, axis=1)))
    return Part(f"lids{'L' if side > 0 else 'R'}", pos, tris, "skin", color,
                {"theta": th, "phi": ph, "lid": np.full(len(pos), side)})


# ---------------------------------------------------------------- brows
def brow(side: float) -> Part:
    s = np.linspace(0, 1, 26)
    theta = side * (7.0 + 31.0 * s)
    phi_mid = 17.5 + 3.2 * np.sin(np.pi * np.clip(s * 1.15, 0, 1)) - 2.0 * s
    half = 2.1 * (1 - s) + 0.8 * s + 0.4 * np.sin(np.pi * s)
    rows = []
    for dphi, lift in ((-1, 0.0004), (1, 0.0004), (1, 0.0022), (-1, 0.0022)):
        th = theta
        ph = phi_mid + dphi * half
        p, n = sk.surface(th, ph)
        rows.append((p + n * lift, th, ph))
    pos = np.concatenate([r[0] for r in rows])
    th = np.concatenate([r[1] for r in rows])
    ph = np.concatenate([r[2] for r in rows])
    m = len(s)
    ring = np.arange(4 * m).reshape(4, m)
    ring = np.concatenate([ring, ring[:1]])
    tris = [grid_tris(ring)]
    for end in (0, m - 1):
        a, b, c, d = ring[:4, end]
        tris.append(quad_tris(np.array([a]), np.array([b]), np.array([c]), np.array([d])))
    color = np.repeat(WHITE[None, :], len(pos), 0)
    return Part(f"brow{'L' if side > 0 else 'R'}", pos, np.concatenate(tris), "brow", color,
                {"theta": th, "phi": ph})


# ---------------------------------------------------------------- mouth
def _arch(radius: float, y_top: float, y_bottom: float, z_front: float, thick: float,
          notch: float, spread: float = 62.0) -> tuple[np.ndarray, np.ndarray]:
    """A horseshoe band of teeth: front face at z_front, with tooth tips scalloped."""
    ang = np.linspace(-spread, spread, 49)
    a = np.radians(ang)
    cz = z_front - radius
    tips = notch * np.abs(np.sin(np.radians(ang) * 10.0))
    ys = [y_top, y_bottom + np.sign(y_bottom - y_top) * -tips, y_bottom + np.sign(y_bottom - y_top) * -tips, y_top]
    rs = [radius, radius, radius - thick, radius - thick]
    rows = []
    for y, r in zip(ys, rs):
        r_ = r * (1 - 0.18 * (np.abs(ang) / spread) ** 2)
        rows.append(np.stack([r_ * np.sin(a), np.broadcast_to(y, ang.shape), cz + r_ * np.cos(a)], -1))
    pos = np.concatenate(rows)
    m = len(ang)
    ring = np.arange(4 * m).reshape(4, m)
    ring = np.concatenate([ring, ring[:1]])
    tris = [grid_tris(ring)]
    for end in (0, m - 1):
        a_, b_, c_, d_ = ring[:4, end]
        tris.append(quad_tris(np.array([a_]), np.array([b_]), np.array([c_]), np.array([d_])))
    return pos, np.concatenate(tris)


def teeth() -> tuple[Part, Part]:
    f = mouth_front()
    y, z = f[1], f[2] - 0.0095
    up_pos, up_tris = _arch(0.021, y + 0.009, y - 0.0022, z, 0.0045, 0.0007)
    lo_pos, lo_tris = _arch(0.0195, y - 0.0080, y - 0.0012, z - 0.0028, 0.0042, 0.0005)
    upper = Part("teethUpper", up_pos, up_tris, "teeth", np.repeat(WHITE[None], len(up_pos), 0),
                 {"jaw": np.zeros(len(up_pos))})
    lower = Part("teethLower", lo_pos, lo_tris, "teeth", np.repeat(WHITE[None], len(lo_pos), 0),
                 {"jaw": np.ones(len(lo_pos))})
    return upper, lower


def tongue() -> Part:
    f = mouth_front()
    centre = np.array([0.0, f[1] - 0.0090, f[2] - 0.034])
    pos, tris, _ = sphere(centre, (0.015, 0.0055, 0.020), 28, 14)
    # flatten the underside, taper the tip
    rel = pos - centre
    rel[:, 1] = np.where(rel[:, 1] < 0, rel[:, 1] * 0.5, rel[:, 1])
    front = np.clip(rel[:, 2] / 0.020, 0, 1)
    rel[:, 0] *= 1 - 0.25 * front
    pos = centre + rel
    tris = orient_outward(pos, tris, centre)
    return Part("tongue", pos, tris, "tongue", np.repeat(WHITE[None], len(pos), 0),
                {"jaw": np.ones(len(pos)), "front": front})


def mouth_cavity() -> Part:
    """A dark bag behind the lips (open at the front) so an open mouth shows an inside."""
    f = mouth_front()
    centre = np.array([0.0, f[1] - 0.002, f[2] - 0.036])
    radii = np.array([0.028, 0.018, 0.031])
    pos, tris, _ = sphere(centre, radii, 32, 20)
    rel = pos - centre
    low_front = np.clip(-rel[:, 1] / radii[1], 0, 1) * np.clip(rel[:, 2] / radii[2], 0, 1)
    pos[:, 1] += 0.45 * low_front * (-rel[:, 1])       # flatten the floor under the lower lip
    keep_vert = rel[:, 2] < 0.80 * radii[2]
    keep = keep_vert[tris].all(axis=1)
    tris = tris[keep]
    used = np.unique(tris)
    remap = np.full(len(pos), -1)
    remap[used] = np.arange(used.size)
    pos, tris = pos[used], remap[tris]
    tris = orient_outward(pos, tris, centre)[:, ::-1]       # seen from inside
    jaw = sk.smoothstep(0.004, -0.008, pos[:, 1] - f[1])
    # the back wall (the throat) follows the jaw less, so it never swings behind the neck
    jaw = jaw * (0.15 + 0.85 * sk.smoothstep(centre[2] - radii[2], centre[2], pos[:, 2]))
    color = np.repeat(WHITE[None], len(pos), 0)
    # face angles so the cavity follows the lips' own displacement fields
    th = np.degrees(np.arctan2(pos[:, 0], pos[:, 2]))
    ph = np.degrees(np.arcsin(pos[:, 1] / np.linalg.norm(pos, axis=1)))
    side = np.where(pos[:, 1] >= f[1], 1.0, -1.0)
    return Part("mouth", pos, tris, "mouth", color, {"jaw": jaw, "theta": th, "phi": ph, "side": side})


# ---------------------------------------------------------------- neck
def neck() -> tuple[np.ndarray, np.ndarray]:
    ang = np.radians(np.linspace(0, 360, 40, endpoint=False))
    ys = np.linspace(-0.064, -0.21, 8)
    rows = []
    for y in ys:
        flare = 1.0 + 0.6 * max(0.0, (-0.16 - y) / 0.05) ** 2
        rows.append(np.stack([0.045 * flare * np.sin(ang), np.full(ang.shape, y),
                              -0.026 + 0.048 * flare * np.cos(ang)], -1))
    pos = np.concatenate(rows[::-1])
    idx = np.arange(len(pos)).reshape(len(ys), len(ang))
    tris = grid_tris(idx, wrap=True)
    tris = orient_outward(pos, tris, np.array([0.0, pos[:, 1].mean(), -0.026]))
    return pos, tris


__all__ = ["EYE_RADIUS",
           "WHITE",
           "eye_centre",
           "mouth_front",
           "eyeball",
           "LidPose",
           "OPEN",
           "lid_positions",
           "lids",
           "brow",
           "teeth",
           "tongue",
           "mouth_cavity",
           "neck"]
