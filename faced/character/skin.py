"""The head's skin: a deformed ellipsoid on a longitude/latitude grid with a mouth slit.

Angles: ``theta`` is longitude in degrees (0 = front, +90 = the character's left, +X),
``phi`` latitude (+90 = crown).  The surface is an ellipsoid plus Gaussian features in
(theta, phi) (nose, brow ridge, sockets, cheekbones, lips, chin, ears).  Along the
mouth line (row ``PHI_MOUTH`` between the corners ``+-THETA_CORNER``) the grid is cut:
vertices there exist twice (upper and lower lip), and each lip continues inward as a
short flap that shows the lips' thickness when the mouth opens.

Consumes nothing; :func:`build_skin` emits a :class:`Part` with attributes ``theta``,
``phi``, ``side`` (+1 upper lip copy / flap, -1 lower, 0 elsewhere), ``flap`` (depth
row 0..3 inside the mouth) and ``jaw`` (how much the vertex follows the jaw, 0..1).
Pure numpy.
"""

from __future__ import annotations

import numpy as np

from faced.character.mesh import Part, grid_tris, quad_tris

PHI_MOUTH = -27.0
THETA_CORNER = 20.0
THETA_EYE = 24.0
PHI_EYE = 4.0
RADII = {"x": 0.076, "top": 0.100, "bottom": 0.100, "front": 0.090, "back": 0.100}

SKIN = np.array([0.80, 0.52, 0.40]) ** 2.2
LIP = np.array([0.72, 0.34, 0.33]) ** 2.2
BLUSH = np.array([0.86, 0.50, 0.42]) ** 2.2
NOSTRIL = np.array([0.35, 0.18, 0.15]) ** 2.2


def gauss(theta, phi, t0, p0, st, sp):
    """exp(-((theta-t0)/st)^2 - ((phi-p0)/sp)^2), angles in degrees."""
    return np.exp(-((theta - t0) / st) ** 2 - ((phi - p0) / sp) ** 2)


def smoothstep(e0, e1, x):
    t = np.clip((np.asarray(x, dtype=float) - e0) / (e1 - e0), 0.0, 1.0)
    return t * t * (3 - 2 * t)


def _knots(spans: list[tuple[float, float, float]]) -> np.ndarray:
    out: list[float] = []
    for a, b, step in spans:
        n = max(1, int(round((b - a) / step)))
        out.extend(np.linspace(a, b, n + 1)[:-1] if out else np.linspace(a, b, n + 1)[:-1])
    out.append(spans[-1][1])
    return np.unique(np.round(out, 6))


THETAS = _knots([(-180, -100, 6.0), (-100, -50, 3.0), (-50, -30, 1.5), (-30, -THETA_CORNER, 1.0),
                 (-THETA_CORNER, THETA_CORNER, 1.0), (THETA_CORNER, 30, 1.0), (30, 50, 1.5),
                 (50, 100, 3.0), (100, 180, 6.0)])[:-1]   # 180 == -180
PHIS = _knots([(-86, -60, 4.0), (-60, -45, 2.0), (-45, PHI_MOUTH, 1.0), (PHI_MOUTH, -15, 1.0),
               (-15, 28, 1.5), (28, 50, 3.0), (50, 86, 4.5)])


def lip_profile(theta):
    """Half-heights (deg) of the upper and lower lip at longitude theta (0 past the corners)."""
    u = np.clip(np.abs(theta) / (THETA_CORNER + 1.5), 0, 1)
    taper = np.sqrt(np.clip(1 - u ** 2, 0, 1))
    bow = 0.8 * np.exp(-((np.abs(theta) - 3.5) / 2.5) ** 2)      # Cupid's bow peaks
    return (3.4 + bow) * taper + 0.3, 4.6 * taper + 0.3


def _bulge(v, h, sign):
    """A lip cushion of half-height h on one side of the slit (sign +1 above, -1 below),
    decaying quickly (and continuously) on the other side."""
    c, w = sign * h * 0.55, h * 0.7
    on_side = np.exp(-((v - c) / w) ** 2)
    at_line = np.exp(-(c / w) ** 2)
    return np.where(sign * v >= 0, on_side, at_line * np.exp(-(v / 0.8) ** 2))


def surface(theta, phi):
    """Skin points (n, 3) and outward base normals for arrays of angles (degrees)."""
    th, ph = np.radians(theta), np.radians(phi)
    d = np.stack([np.sin(th) * np.cos(ph), np.sin(ph), np.cos(th) * np.cos(ph)], axis=-1)
    ry = np.where(ph > 0, RADII["top"], RADII["bottom"])
    rz = np.where(np.cos(th) > 0, RADII["front"], RADII["back"])
    rx = RADII["x"] * (1 - 0.22 * smoothstep(-8, -62, phi) * smoothstep(110, 30, np.abs(theta)))
    rx = rx * (1 - 0.03 * smoothstep(20, 70, phi))
    p = d * np.stack([rx, ry, rz], axis=-1)
    n = d / np.stack([rx, ry, rz], axis=-1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)

    at, t = np.abs(theta), theta
    up_h, lo_h = lip_profile(theta)
    v = phi - PHI_MOUTH
    off = np.zeros_like(th)
    # nose: ridge from the bridge to the tip, tip, wings
    ridge = smoothstep(8, -12, phi) * np.exp(-((phi + 12) / 4.5) ** 2 * (phi < -12))
    off += 0.017 * ridge * np.exp(-(t / (3.6 + 0.12 * np.clip(-phi, 0, 20))) ** 2)
    off += 0.008 * gauss(t, phi, 0, -13, 5.5, 4.0)
    off += 0.0055 * (gauss(t, phi, 7.5, -15, 3.5, 2.8) + gauss(t, phi, -7.5, -15, 3.5, 2.8))
    # brow ridge, eye sockets, cheekbones, temples
    off += 0.005 * (gauss(t, phi, 22, 15, 14, 4.5) + gauss(t, phi, -22, 15, 14, 4.5))
    off -= 0.006 * (gauss(t, phi, THETA_EYE, PHI_EYE, 8, 6) + gauss(t, phi, -THETA_EYE, PHI_EYE, 8, 6))
    off += 0.006 * (gauss(t, phi, 38, -8, 10, 7) + gauss(t, phi, -38, -8, 10, 7))
    off -= 0.003 * (gauss(t, phi, 58, 14, 7, 9) + gauss(t, phi, -58, 14, 7, 9))
    # muzzle, lips (upper bulge, lower bulge, crease on the line), chin
    off += 0.010 * gauss(t, phi, 0, PHI_MOUTH - 5, 24, 14)
    fade = smoothstep(THETA_CORNER + 1.0, THETA_CORNER - 3.0, at)
    off += 0.0042 * _bulge(v, up_h, 1.0) * fade
    off += 0.0050 * _bulge(v, lo_h, -1.0) * fade
    off -= 0.0016 * np.exp(-(v / 0.9) ** 2) * smoothstep(THETA_CORNER + 3, THETA_CORNER - 4, at)
    off -= 0.0015 * gauss(t, phi, 0, PHI_MOUTH - 8, 14, 2.2)              # mentolabial sulcus
    off += 0.012 * gauss(t, phi, 0, -45, 11, 7)
    # occiput: the skull reaches further back and up than the face
    off += 0.014 * gauss(180 - at, phi, 0, 22, 75, 32)
    # ears: a bump on each side
    off += 0.010 * (gauss(t, phi, 93, 1, 4.5, 10) + gauss(t, phi, -93, 1, 4.5, 10))
    return p + n * off[..., None], n


def skin_color(theta, phi):
    t, v = theta, phi - PHI_MOUTH
    up_h, lo_h = lip_profile(theta)
    lip = np.where(v >= 0, smoothstep(up_h + 0.8, up_h - 0.6, v), smoothstep(-lo_h - 0.8, -lo_h + 0.6, v))
    lip = lip * smoothstep(THETA_CORNER + 1.5, THETA_CORNER - 1.0, np.abs(t))
    blush = 0.5 * (gauss(t, phi, 34, -14, 9, 7) + gauss(t, phi, -34, -14, 9, 7))
    nostril = gauss(t, phi, 4.2, -17.2, 1.8, 1.3) + gauss(t, phi, -4.2, -17.2, 1.8, 1.3)
    c = SKIN + (BLUSH - SKIN) * blush[:, None]
    c = c + (LIP - c) * lip[:, None]
    return c + (NOSTRIL - c) * np.clip(nostril, 0, 1)[:, None]


def jaw_weight(theta, phi, side):
    """How much a skin vertex follows the jaw: 0 above the mouth line, rising below it to 1
    on the chin; on the lower lip's edge it starts at a lens-shaped opening (1 in the
    middle, 0 at the corners) so an open mouth is oval; 0 behind the jaw hinge."""
    v = phi - PHI_MOUTH
    at = np.abs(theta)
    lens = np.sqrt(np.clip(1 - (at / THETA_CORNER) ** 2, 0, 1))
    depth = 5.0 + 5.0 * smoothstep(0, THETA_CORNER + 10, at)
    below = (v < -1e-6) | (side < 0)
    sharp = np.where(below, lens + (1 - lens) * smoothstep(0, depth, -v), 0.0)
    # past the corners the jaw's edge is a smooth blend across the mouth line (no crease)
    outside = smoothstep(THETA_CORNER - 1, THETA_CORNER + 7, at) * (side == 0)
    smooth = smoothstep(5.0, -depth, v)
    w = (1 - outside) * sharp + outside * smooth
    lateral = smoothstep(95, 45, at)
    throat = smoothstep(-88, -56, phi)      # the skin under the chin stretches, it does not swing in
    return w * lateral * throat


def build_skin() -> Part:
    th, ph = THETAS, PHIS
    T, P = np.meshgrid(th, ph)           # rows = latitude (bottom to top), cols = longitude
    rows, cols = T.shape
    theta = [T.ravel()]
    phi = [P.ravel()]
    side = [np.zeros(T.size)]
    flap = [np.zeros(T.size)]
    grid = np.arange(T.size).reshape(rows, cols)
    n = T.size
    jm = int(np.argmin(np.abs(ph - PHI_MOUTH)))
    c0 = int(np.argmin(np.abs(th + THETA_CORNER)))
    c1 = int(np.argmin(np.abs(th - THETA_CORNER)))
    slit = np.arange(c0 + 1, c1)
    side[0][grid[jm, slit]] = 1.0
    # lower-lip copies of the slit row
    lower = np.arange(n, n + slit.size)
    theta.append(th[slit])
    phi.append(np.full(slit.size, PHI_MOUTH))
    side.append(np.full(slit.size, -1.0))
    flap.append(np.zeros(slit.size))
    n += slit.size
    below = grid.copy()
    below[jm, slit] = lower

    tris = [grid_tris(below[: jm + 1], wrap=True), grid_tris(grid[jm:], wrap=True)]
    # poles
    bottom, top = n, n + 1
    theta.append(np.array([0.0, 0.0]))
    phi.append(np.array([-90.0, 90.0]))
    side.append(np.zeros(2))
    flap.append(np.zeros(2))
    n += 2
    ring0 = grid[0]
    ringN = grid[-1]
    nxt0, nxtN = np.roll(ring0, -1), np.roll(ringN, -1)
    tris.append(np.stack([np.full(cols, bottom), nxt0, ring0], 1))
    tris.append(np.stack([ringN, nxtN, np.full(cols, top)], 1))

    # inner lip flaps: K rows going into the mouth from each lip edge
    k_rows = 3
    span = np.arange(c0, c1 + 1)
    up_rows = [grid[jm, span]]
    lo_rows = [np.concatenate([[grid[jm, c0]], lower, [grid[jm, c1]]])]
    for k in range(1, k_rows + 1):
        for rows_, s in ((up_rows, 1.0), (lo_rows, -1.0)):
            new = np.arange(n, n + slit.size)
            rows_.append(np.concatenate([[grid[jm, c0]], new, [grid[jm, c1]]]))
            theta.append(th[slit])
            phi.append(np.full(slit.size, PHI_MOUTH))
            side.append(np.full(slit.size, s))
            flap.append(np.full(slit.size, float(k)))
            n += slit.size
    for k in range(k_rows):
        a, b = up_rows[k + 1], up_rows[k]            # flap row below the edge row
        tris.append(quad_tris(a[:-1], a[1:], b[1:], b[:-1]))
        a, b = lo_rows[k], lo_rows[k + 1]
        tris.append(quad_tris(a[:-1], a[1:], b[1:], b[:-1]))

    theta_a = np.concatenate(theta)
    phi_a = np.concatenate(phi)
    side_a = np.concatenate(side)
    flap_a = np.concatenate(flap)
    pos, normal = surface(theta_a, phi_a)
    pos[bottom] = surface(np.array([0.0]), np.array([-90.0]))[0][0]
    pos[top] = surface(np.array([0.0]), np.array([90.0]))[0][0]
    # flaps: curl in and toward the inside of each lip, tapering to the corners
    u = np.clip(np.abs(theta_a) / THETA_CORNER, 0, 1)
    taper = np.sqrt(np.clip(1 - u ** 2, 0, 1))
    depth = np.array([0.0, 0.0032, 0.0062, 0.0088])[flap_a.astype(int)]
    lift = np.array([0.0, 0.0012, 0.0026, 0.0034])[flap_a.astype(int)]
    is_flap = flap_a > 0
    pos[is_flap, 2] -= (depth * taper)[is_flap]
    pos[is_flap, 1] += (side_a * lift * taper)[is_flap]

    color = skin_color(theta_a, phi_a)
    color[is_flap] = LIP * (1.0 - 0.12 * flap_a[is_flap, None])
    jaw = jaw_weight(theta_a, phi_a, side_a)
    tri = np.concatenate(tris)
    return Part("skin", pos, tri, "skin", color,
                {"theta": theta_a, "phi": phi_a, "side": side_a, "flap": flap_a, "jaw": jaw})


__all__ = ["PHI_MOUTH",
           "THETA_CORNER",
           "THETA_EYE",
           "PHI_EYE",
           "RADII",
           "SKIN",
           "LIP",
           "BLUSH",
           "NOSTRIL",
           "gauss",
           "smoothstep",
           "THETAS",
           "PHIS",
           "lip_profile",
           "surface",
           "skin_color",
           "jaw_weight",
           "build_skin"]
