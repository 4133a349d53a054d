"""Action units from 68 landmarks: the paper's Tables I and II, then extra AUs.

Consumes a landmark shape (68, 2) already normalised to the neutral face (see
:func:`align_to`) and a :class:`NeutralFace`; emits AU weights in [0, 1] as a vector in
the order of :data:`AU_KEYS`.

The paper (Valls Garolera et al., section II.A):  each AU has a *state* S (a landmark
distance combination, Table I), a normaliser N (an MPEG-4 FAPU measured on the neutral
face, Table II) and a maximum displacement D_max (Table II):

    D = (S_current - S_neutral) / N            (signed; the paper writes |.|)
    w = min(D / D_max, 1)  for D >= 0, else 0

The paper's absolute value hides a sign: brows up (AU2) and down (AU4) are the same
state moving in opposite directions, and so are eyelid raised (AU5) and closed (AU43).
Here every AU takes one sign of its state's displacement (see :data:`AU_TABLE`).  Sides
are the subject's own: ``L`` uses the subject's left eye (42-47), brow (22-26) and mouth
corner (54).

Beyond the paper (docs/retarget.md lists every formula): AU1 inner brow raiser, AU15
lip corner depressor (a corner dropping below the middle of the lips), AU18 pucker and AU22
funnel (mouth narrowing, closed or open), AU20 lip stretcher, AU26 jaw drop, AU30 jaw
sideways.  Pure module: numpy only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from faced.errors import SourceError
from faced.retarget.types import N_LANDMARKS, PAPER_AU_KEYS

# ---- landmark groups (iBUG 300-W, 0-based) ---------------------------------------------
#: Points that barely move with expressions: upper jaw contour, nose, eye corners.  Used
#: for the similarity alignment to the neutral face and for head pose.
RIGID = np.array([0, 1, 2, 14, 15, 16, 27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 39, 42, 45])
RIGHT_EYE = np.arange(36, 42)
LEFT_EYE = np.arange(42, 48)

#: Left-right mirror permutation of the 68 indices (for mirrored, selfie-view frames).
MIRROR = np.array(
    list(range(16, -1, -1))                      # jaw
    + list(range(26, 16, -1))                    # brows
    + [27, 28, 29, 30, 35, 34, 33, 32, 31]       # nose
    + [45, 44, 43, 42, 47, 46, 39, 38, 37, 36, 41, 40]   # eyes
    + [54, 53, 52, 51, 50, 49, 48, 59, 58, 57, 56, 55]   # outer lips
    + [64, 63, 62, 61, 60, 67, 66, 65]           # inner lips
)

# ---- Table I: states as linear combinations of landmark distances ---------------------
# Each state is sum(coef * dist(a, b)).
_STATES: dict[str, list[tuple[float, int, int]]] = {
    "mouth": [(1 / 3, 61, 67), (1 / 3, 62, 66), (1 / 3, 63, 65)],
    "smileL": [(1.0, 54, 33), (-1.0, 42, 54)],
    "smileR": [(1.0, 48, 33), (-1.0, 39, 48)],
    "sideL": [(1.0, 54, 45), (-1.0, 54, 33)],
    "sideR": [(1.0, 48, 36), (-1.0, 48, 33)],
    "browL": [(1 / 3, 22, 42), (1 / 3, 23, 47), (1 / 3, 24, 46)],
    "browR": [(1 / 3, 21, 39), (1 / 3, 20, 40), (1 / 3, 19, 41)],
    "lidL": [(0.5, 44, 46), (0.5, 43, 47)],
    "lidR": [(0.5, 38, 40), (0.5, 37, 41)],
    # beyond the paper
    "innerBrow": [(0.5, 21, 39), (0.5, 22, 42)],
    "width": [(1.0, 48, 54)],
    "jaw": [(1.0, 8, 33)],
}
STATE_NAMES: tuple[str, ...] = tuple(_STATES)

# ---- Table II: FAPUs (measured on the neutral face) ------------------------------------
_FAPUS: dict[str, list[tuple[float, int, int]]] = {
    "MSN": [(1.0, 33, 62)],
    "MW": [(1.0, 48, 54)],
    "ES": [(0.5, 36, 39), (0.5, 42, 45), (1.0, 39, 42)],
    "ENS": [(1.0, 27, 33)],
    "IRIS_L": [(1.0, 44, 46)],
    "IRIS_R": [(1.0, 37, 41)],
}
FAPU_NAMES: tuple[str, ...] = tuple(_FAPUS)


@dataclass(frozen=True)
class AUSpec:
    """One AU: ``w = clip(sign * (S - S_neutral) / FAPU / d_max, 0, 1)``."""

    key: str
    state: str
    sign: float
    fapu: str
    d_max: float
    paper: bool


#: Signs: brow state grows when the brow rises (AU2) and shrinks when it lowers (AU4);
#: the lid state grows when the eye widens (AU5) and shrinks when it closes (AU43); the
#: mouth-sideways state of a corner shrinks when the mouth moves toward that side (the
#: corner nears the outer eye corner and leaves the nose tip).
AU_TABLE: tuple[AUSpec, ...] = (
    AUSpec("AU27", "mouth", +1, "MSN", 1.0, True),
    AUSpec("AU2L", "browL", +1, "ENS", 0.2, True),
    AUSpec("AU2R", "browR", +1, "ENS", 0.2, True),
    AUSpec("AU4L", "browL", -1, "ES", 0.1, True),
    AUSpec("AU4R", "browR", -1, "ES", 0.1, True),
    AUSpec("AU5L", "lidL", +1, "IRIS_L", 0.6, True),
    AUSpec("AU5R", "lidR", +1, "IRIS_R", 0.6, True),
    AUSpec("AU43L", "lidL", -1, "IRIS_L", 0.4, True),
    AUSpec("AU43R", "lidR", -1, "IRIS_R", 0.4, True),
    AUSpec("AU12L", "smileL", +1, "MSN", 0.4, True),
    AUSpec("AU12R", "smileR", +1, "MSN", 0.4, True),
    AUSpec("AU14L", "sideL", -1, "MW", 0.2, True),
    AUSpec("AU14R", "sideR", -1, "MW", 0.2, True),
    # beyond the paper
    AUSpec("AU1", "innerBrow", +1, "ENS", 0.15, False),
    AUSpec("AU26", "jaw", +1, "ENS", 0.5, False),
)
assert tuple(s.key for s in AU_TABLE[:13]) == PAPER_AU_KEYS

#: Extra AUs computed by formulas that are not one signed state (see ``_extras``).
EXTRA_KEYS: tuple[str, ...] = ("AU15L", "AU15R", "AU18", "AU22", "AU20", "AU30L", "AU30R")
#: D_max of the extra AUs: narrowing / widening as a fraction of MW, mouth opening at
#: which a narrow mouth counts as a funnel (fraction of MSN), chin shift (MW).
EXTRA_D_MAX: dict[str, float] = {"AU15L": 0.2, "AU15R": 0.2, "AU18": 0.25, "AU22": 0.25, "AU20": 0.2,
                                 "AU30L": 0.2, "AU30R": 0.2}
FUNNEL_OPEN = 0.3

AU_KEYS: tuple[str, ...] = tuple(s.key for s in AU_TABLE) + EXTRA_KEYS
AU_INDEX: dict[str, int] = {k: i for i, k in enumerate(AU_KEYS)}
N_AUS = len(AU_KEYS)


def _pairs(table: dict[str, list[tuple[float, int, int]]]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Index arrays (a, b) of all distances and a (n_rows, n_pairs) coefficient matrix."""
    pairs: list[tuple[int, int]] = []
    for terms in table.values():
        for _, a, b in terms:
            if (a, b) not in pairs:
                pairs.append((a, b))
    coef = np.zeros((len(table), len(pairs)))
    for r, terms in enumerate(table.values()):
        for c, a, b in terms:
            coef[r, pairs.index((a, b))] += c
    arr = np.array(pairs)
    return arr[:, 0], arr[:, 1], coef


_SA, _SB, _SCOEF = _pairs(_STATES)
_FA, _FB, _FCOEF = _pairs(_FAPUS)
_STATE_ROW = {n: i for i, n in enumerate(STATE_NAMES)}
_FAPU_ROW = {n: i for i, n in enumerate(FAPU_NAMES)}
_SPEC_STATE = np.array([_STATE_ROW[s.state] for s in AU_TABLE])
_SPEC_SIGN = np.array([s.sign for s in AU_TABLE])
_SPEC_FAPU = np.array([_FAPU_ROW[s.fapu] for s in AU_TABLE])


def states(points: np.ndarray) -> np.ndarray:
    """The AU states (Table I plus the extra ones) of one shape, ordered as STATE_NAMES."""
    d = points[_SA] - points[_SB]
    return _SCOEF @ np.sqrt((d * d).sum(axis=1))


def fapus(points: np.ndarray) -> np.ndarray:
    """The FAPU normalisers (Table II) of a (neutral) shape, ordered as FAPU_NAMES."""
    d = points[_FA] - points[_FB]
    return _FCOEF @ np.sqrt((d * d).sum(axis=1))


# ---- normalisation: similarity alignment ------------------------------------------------
def similarity(src: np.ndarray, dst: np.ndarray) -> tuple[complex, complex]:
    """Least-squares similarity (rotation, uniform scale, translation) taking ``src``
    points onto ``dst`` points, as complex numbers: ``z -> a * z + b``.

    ``src``/``dst``: (n, 2).  No reflection is possible (a proper similarity).
    """
    zs = src[:, 0] + 1j * src[:, 1]
    zd = dst[:, 0] + 1j * dst[:, 1]
    ms, md = zs.mean(), zd.mean()
    zs = zs - ms
    den = (zs.real * zs.real + zs.imag * zs.imag).sum()
    a = (np.conj(zs) * (zd - md)).sum() / den if den > 0 else 0j
    return complex(a), complex(md - a * ms)


def apply_similarity(points: np.ndarray, a: complex, b: complex) -> np.ndarray:
    """Apply ``z -> a z + b`` to (n, 2) points."""
    z = a * (points[:, 0] + 1j * points[:, 1]) + b
    return np.stack([z.real, z.imag], axis=1)


def align_to(points: np.ndarray, reference: np.ndarray, index: np.ndarray = RIGID) -> np.ndarray:
    """``points`` moved by the similarity that best maps ``points[index]`` onto
    ``reference[index]``: translation, scale and in-plane roll removed."""
    a, b = similarity(points[index], reference[index])
    return apply_similarity(points, a, b)


def canonical(points: np.ndarray) -> np.ndarray:
    """A shape in the canonical frame: rigid-point centroid at 0, the line from the
    subject's right eye centre to the left eye centre along +x, eye centres 100 apart."""
    right = points[RIGHT_EYE].mean(axis=0)
    left = points[LEFT_EYE].mean(axis=0)
    v = complex(*(left - right))
    if abs(v) < 1e-9:
        raise SourceError(f"degenerate face: eye centres coincide at {tuple(right)}")
    a = 100.0 / v                                # rotate v onto +x, scale to 100
    c = points[RIGID].mean(axis=0)
    return apply_similarity(points, a, -a * complex(*c))


# ---- the neutral face and the AU computation --------------------------------------------
@dataclass(frozen=True)
class NeutralFace:
    """The neutral shape (canonical frame) with its states and FAPUs, prepared once."""

    shape: np.ndarray       # (68, 2)
    states: np.ndarray      # (n_states,)
    fapus: np.ndarray       # (n_fapus,)

    @classmethod
    def from_shape(cls, shape: np.ndarray) -> NeutralFace:
        """Check and prepare a neutral shape.  Raises SourceError for a degenerate one
        (eyes closed, collapsed mouth...: a FAPU below 1 % of the eye distance)."""
        shape = np.asarray(shape, dtype=float)
        if shape.shape != (N_LANDMARKS, 2) or not np.isfinite(shape).all():
            raise SourceError(f"neutral shape must be 68 finite (x, y) points; got array {shape.shape}")
        shape = canonical(shape)
        f = fapus(shape)
        small = [f"{n}={v:.2f}" for n, v in zip(FAPU_NAMES, f) if not v > 1.0]
        if small:
            raise SourceError(
                "degenerate neutral face: FAPU " + ", ".join(small)
                + " (eye centres = 100; each FAPU must exceed 1: eyes open, face frontal)")
        return cls(shape, states(shape), f)


class AUComputer:
    """Shape -> AU weights vector (order :data:`AU_KEYS`), measured against a neutral.

    Consumes: a NeutralFace and optional D_max overrides ``{AU key: value}``; per frame a
    (68, 2) shape in any position, scale and in-plane rotation (pixels, or frontalised
    millimetres).  The shape is aligned to the neutral by the least-squares similarity
    of the rigid points (:func:`similarity`); since states are distances, only the
    alignment's scale and rotation are needed, so the shape itself is never moved.
    Emits: (N_AUS,) float array in [0, 1] (a new array).
    """

    def __init__(self, neutral: NeutralFace, d_max: dict[str, float] | None = None) -> None:
        d_max = dict(d_max or {})
        unknown = sorted(set(d_max) - set(AU_KEYS))
        if unknown:
            raise SourceError(f"d_max: unknown AU keys {unknown}; known: {', '.join(AU_KEYS)}")
        bad = {k: v for k, v in d_max.items() if not (isinstance(v, (int, float)) and v > 0)}
        if bad:
            raise SourceError(f"d_max: values must be > 0; got {bad}")
        self.neutral = neutral
        self._n = len(AU_TABLE)
        dm = np.array([d_max.get(s.key, s.d_max) for s in AU_TABLE])
        ex = {k: d_max.get(k, v) for k, v in EXTRA_D_MAX.items()}
        f = dict(zip(FAPU_NAMES, neutral.fapus))
        sn = dict(zip(STATE_NAMES, neutral.states))
        mw, msn = float(f["MW"]), float(f["MSN"])
        # One matrix turns the landmark differences |z_a - z_b| into [the n signed-AU
        # states, mouth width, lip gap]; rows are pre-scaled by sign / (FAPU * D_max).
        coef = _SPEC_SIGN / (neutral.fapus[_SPEC_FAPU] * dm)
        rows = np.vstack([_SCOEF[_SPEC_STATE] * coef[:, None],
                          _SCOEF[_STATE_ROW["width"]], _SCOEF[_STATE_ROW["mouth"]]])
        self._rows = rows
        self._offset = np.concatenate([neutral.states[_SPEC_STATE] * coef,
                                       [sn["width"], sn["mouth"]]])
        # differences as one (n_pairs + 3, 68) matrix: the pairs, then chin minus nose tip,
        # then each mouth corner minus the middle of the lips (mean of 51 and 57)
        diff = np.zeros((len(_SA) + 3, N_LANDMARKS))
        diff[np.arange(len(_SA)), _SA] += 1.0
        diff[np.arange(len(_SB)), _SB] -= 1.0
        diff[-3, 8], diff[-3, 33] = 1.0, -1.0
        for row, corner in ((-2, 54), (-1, 48)):
            diff[row, corner], diff[row, 51], diff[row, 57] = 1.0, -0.5, -0.5
        self._npairs = len(_SA)
        self._diff = diff.astype(complex)
        # centring of the rigid points: zc = C z
        cen = np.zeros((len(RIGID), N_LANDMARKS))
        cen[np.arange(len(RIGID)), RIGID] = 1.0
        cen[:, RIGID] -= 1.0 / len(RIGID)
        self._centre = cen.astype(complex)
        sh = neutral.shape
        zr = sh[RIGID, 0] + 1j * sh[RIGID, 1]
        self._ref = zr - zr.mean()
        u = sh[LEFT_EYE].mean(axis=0) - sh[RIGHT_EYE].mean(axis=0)
        u = u / float(np.hypot(*u))
        self._left_conj = complex(u[0], -u[1])
        self._chin0 = float((sh[8] - sh[33]) @ u)
        dn = np.array([-u[1], u[0]])                     # toward the chin (image y down)
        self._down_conj = complex(dn[0], -dn[1])
        mid = (sh[51] + sh[57]) / 2.0
        self._corner0_l = float((sh[54] - mid) @ dn)
        self._corner0_r = float((sh[48] - mid) @ dn)
        self._frown_l = 1.0 / (msn * ex["AU15L"])
        self._frown_r = 1.0 / (msn * ex["AU15R"])
        self._narrow_k = 1.0 / (mw * ex["AU18"])
        self._funnel_k = 1.0 / (mw * ex["AU22"])
        self._wide_k = 1.0 / (mw * ex["AU20"])
        self._jaw_l = 1.0 / (mw * ex["AU30L"])
        self._jaw_r = 1.0 / (mw * ex["AU30R"])
        self._open_k = 1.0 / (msn * FUNNEL_OPEN)
        self._i12 = (AU_INDEX["AU12L"], AU_INDEX["AU12R"])
        self._cplx = np.array([1.0, 1.0j])

    def __call__(self, shape: np.ndarray) -> np.ndarray:
        return np.array(self.values(shape))

    def values(self, shape: np.ndarray) -> list[float]:
        """The AU weights as a list (order :data:`AU_KEYS`).  ``shape``: (68, 2) real, or
        (68,) complex x + iy."""
        if shape.ndim == 1:
            z = shape
        elif shape.dtype == np.float64 and shape.flags.c_contiguous:
            z = shape.view(np.complex128)[:, 0]
        else:
            z = shape @ self._cplx
        zc = self._centre @ z
        den = np.vdot(zc, zc).real
        if not den > 1e-9:
            raise SourceError("degenerate face: all rigid landmarks coincide")
        a = complex(np.vdot(zc, self._ref)) / den             # similarity z -> a z + b
        dz = self._diff @ z
        v = self._rows @ np.abs(dz[:self._npairs])
        v *= abs(a)
        v -= self._offset
        n = self._n
        dw, dm = v[n:].tolist()
        w = np.minimum(np.maximum(v[:n], 0.0), 1.0).tolist()
        chin, corner_l, corner_r = dz[-3:].tolist()
        # AU15 lip corner depressor: a corner further below the middle of the lips than in
        # the neutral (along the neutral's down direction, after the alignment's rotation)
        ad = a * self._down_conj
        fl = min(max(((ad * corner_l).real - self._corner0_l) * self._frown_l, 0.0), 1.0)
        fr = min(max(((ad * corner_r).real - self._corner0_r) * self._frown_r, 0.0), 1.0)
        # AU18 pucker / AU22 funnel: mouth narrower than neutral, split by openness
        narrow = min(max(-dw * self._narrow_k, 0.0), 1.0)
        openness = min(max(dm * self._open_k, 0.0), 1.0)
        # AU20 stretcher: widening not explained by a smile
        smile = max(w[self._i12[0]], w[self._i12[1]])
        # AU30 jaw sideways: chin offset from the nose tip along the subject's left
        shift = (a * chin * self._left_conj).real - self._chin0
        w += (fl, fr, narrow * (1.0 - openness),
              min(max(-dw * self._funnel_k, 0.0), 1.0) * openness,
              min(max(dw * self._wide_k - smile, 0.0), 1.0),
              min(max(shift * self._jaw_l, 0.0), 1.0),
              min(max(-shift * self._jaw_r, 0.0), 1.0))
        return w

    def as_dict(self, values: np.ndarray) -> dict[str, float]:
        return dict(zip(AU_KEYS, values.tolist()))
