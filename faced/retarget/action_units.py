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
sideways, the issue 9 AUs (AU7, AU9, AU10, AU16, AU24, AU28, AU17, AU14D) and MSL/MSR, the
lips' midline moving sideways (ARKit mouthLeft/Right; the paper's AU14 also moves with a
smile).  Pure module: numpy only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from faced.core.landmarks import MIRROR
from faced.errors import SourceError
from faced.retarget import smile_parts
from faced.retarget.measures import DISTANCES, MEASURE_INDEX, N_MEASURES, RIGID, Measurer, as_complex, measure_shape
from faced.retarget.types import N_LANDMARKS, PAPER_AU_KEYS

__all__ = ["AU_TABLE", "AU_KEYS", "AU_INDEX", "N_AUS", "EXTRA_KEYS", "RIGID", "MIRROR", "AUSpec",
           "NeutralFace", "AUComputer", "STRETCH_RISE", "smile_slopes", "states", "fapus", "similarity", "align_to",
           "canonical", "apply_similarity"]

# ---- landmark groups (iBUG 300-W, 0-based) ---------------------------------------------
RIGHT_EYE = np.arange(36, 42)
LEFT_EYE = np.arange(42, 48)


# ---- the AU table ------------------------------------------------------------------------
STATE_NAMES: tuple[str, ...] = tuple(DISTANCES)[:12]
FAPU_NAMES: tuple[str, ...] = ("MSN", "MW", "ES", "ENS", "IRIS_L", "IRIS_R")


@dataclass(frozen=True)
class AUSpec:
    """One AU: ``w = clip(sign * (m - m_rest) / FAPU / d_max, 0, 1)`` on measure ``state``.

    ``rest_q``: the quantile of the measure over a long window that the adaptive neutral
    takes as this AU's rest value and ``rest_tol`` how far (x D_max) that rest may be from
    the population prior (docs/retarget.md); ``gate``: "closed" multiplies the
    weight by (1 - mouth openness) (lip thickness means little with the lips apart);
    ``minus``: an AU whose weight is subtracted (a dimple is a lateral pull that is not a smile);
    ``rest_back``: the share of that tolerance the rest may move *against* the AU's
    direction (0 for the lip corners: smile and frown are each other's opposite, and a
    smiling start would otherwise read every later neutral frame as a frown, a sad start
    every later one as a smile).
    """

    key: str
    state: str
    sign: float
    fapu: str
    d_max: float
    paper: bool
    rest_q: float = 0.5
    gate: str = ""
    minus: str = ""
    rest_tol: float = 1.0
    rest_back: float = 1.0


#: Signs: brow state grows when the brow rises (AU2) and shrinks when it lowers (AU4);
#: the lid state grows when the eye widens (AU5) and shrinks when it closes (AU43); the
#: mouth-sideways state of a corner shrinks when the mouth moves toward that side (the
#: corner nears the outer eye corner and leaves the nose tip).
AU_TABLE: tuple[AUSpec, ...] = (
    AUSpec("AU27", "mouth", +1, "MSN", 1.0, True, 0.1),
    AUSpec("AU2L", "browL", +1, "ENS", 0.2, True, 0.5, "", "", 1.5),
    AUSpec("AU2R", "browR", +1, "ENS", 0.2, True, 0.5, "", "", 1.5),
    AUSpec("AU4L", "browL", -1, "ES", 0.1, True, 0.2, "", "", 1.5),
    AUSpec("AU4R", "browR", -1, "ES", 0.1, True, 0.2, "", "", 1.5),
    AUSpec("AU5L", "lidL", +1, "IRIS_L", 0.6, True, 0.9, "", "", 3.0),
    AUSpec("AU5R", "lidR", +1, "IRIS_R", 0.6, True, 0.9, "", "", 3.0),
    AUSpec("AU43L", "lidL", -1, "IRIS_L", 0.4, True, 0.6, "", "", 3.0),
    AUSpec("AU43R", "lidR", -1, "IRIS_R", 0.4, True, 0.6, "", "", 3.0),
    AUSpec("AU12L", "smileL", +1, "MSN", 0.4, True, 0.35, "", "", 0.6, 0.0),
    AUSpec("AU12R", "smileR", +1, "MSN", 0.4, True, 0.35, "", "", 0.6, 0.0),
    AUSpec("AU14L", "sideL", -1, "MW", 0.2, True, 0.3, "", "", 0.6),
    AUSpec("AU14R", "sideR", -1, "MW", 0.2, True, 0.3, "", "", 0.6),
    # beyond the paper
    AUSpec("AU1", "innerBrow", +1, "ENS", 0.15, False, 0.5, "", "", 1.5),
    AUSpec("AU26", "jaw", +1, "ENS", 0.5, False, 0.15, "", "", 3.0),
    AUSpec("AU15L", "cornerL", +1, "MSN", 0.35, False, 0.8, "", "", 0.6, 0.0),
    AUSpec("AU15R", "cornerR", +1, "MSN", 0.35, False, 0.8, "", "", 0.6, 0.0),
    AUSpec("AU30L", "chin", +1, "MW", 0.3, False, 0.8, "", "", 0.6),
    AUSpec("AU30R", "chin", -1, "MW", 0.3, False, 0.2, "", "", 0.6),
    AUSpec("AU7L", "lowLidL", -1, "IRIS_L", 0.5, False, 0.3, "", "", 3.0),
    AUSpec("AU7R", "lowLidR", -1, "IRIS_R", 0.5, False, 0.3, "", "", 3.0),
    AUSpec("AU9L", "nostrilL", -1, "ENS", 0.12, False, 0.2, "", "", 3.0),
    AUSpec("AU9R", "nostrilR", -1, "ENS", 0.12, False, 0.2, "", "", 3.0),
    AUSpec("AU10L", "upperLipL", -1, "MSN", 0.35, False, 0.3, "", "", 3.0),
    AUSpec("AU10R", "upperLipR", -1, "MSN", 0.35, False, 0.3, "", "", 3.0),
    AUSpec("AU16L", "lowerLipL", -1, "MSN", 0.6, False, 0.3, "", "", 3.0),
    AUSpec("AU16R", "lowerLipR", -1, "MSN", 0.6, False, 0.3, "", "", 3.0),
    AUSpec("AU24L", "lipsL", -1, "MSN", 0.8, False, 0.2, "closed", "", 3.0),
    AUSpec("AU24R", "lipsR", -1, "MSN", 0.8, False, 0.2, "closed", "", 3.0),
    AUSpec("AU28T", "lipUpper", -1, "MSN", 0.35, False, 0.2, "closed", "", 3.0),
    AUSpec("AU28B", "lipLower", -1, "MSN", 0.35, False, 0.2, "closed", "", 3.0),
    AUSpec("AU17", "chinLip", -1, "MSN", 0.3, False, 0.2, "closed", "", 3.0),
    AUSpec("AU14DL", "lateralL", +1, "MW", 0.15, False, 0.8, "", "AU12L", 3.0),
    AUSpec("AU14DR", "lateralR", +1, "MW", 0.15, False, 0.8, "", "AU12R", 3.0),
    AUSpec("MSL", "mouthSide", +1, "MW", 0.25, False, 0.5, "", "", 0.6),
    AUSpec("MSR", "mouthSide", -1, "MW", 0.25, False, 0.5, "", "", 0.6),
)
assert tuple(s.key for s in AU_TABLE[:13]) == PAPER_AU_KEYS

#: Extra AUs computed from the mouth width and openness (see ``AUComputer.values``).
EXTRA_KEYS: tuple[str, ...] = ("AU18", "AU22", "AU20", "JAW")
#: D_max of the width AUs: narrowing as a fraction of MW; the stretch (AU20) as the lip corners'
#: sideways pull not explained by their rise, in MSN per corner (JAW has none: it is
#: sqrt(AU27 x AU26), each by its own D_max).
EXTRA_D_MAX: dict[str, float] = {"AU18": 0.25, "AU22": 0.25, "AU20": 0.5}
#: a lip corner's sideways pull (the lateral measure beyond its rest) is a stretch (AU20) for the
#: part beyond STRETCH_RISE x its rise (the corner measure above the frown's rest): a smile pulls
#: the corners up *and* out (real smiles: out 0.5-1.6 x up, docs/fidelity.md round 29), a stretch
#: straight out; the paper's smile state d(54,33) - d(42,54) grows ~2-3 x faster with the sideways
#: pull than with the rise, so that part is taken off it (its slope at the template, per side)
STRETCH_RISE = 3.0
#: ... from this many MSN on, whole from twice it (a pull this small is a real smile's onset as often as a
#: stretch: wolfgang's)
STRETCH_BAND = 0.07
FUNNEL_OPEN = 0.3
#: the lip gap (AU27 units) a full smile (AU12 = 1) parts over closed teeth: a broad smile
#: raises the upper lip off the teeth (AU10 + AU12 + AU25) with the jaw barely down, and
#: dlib's chin follows its lower lip (docs/fidelity.md round 10), so that share of the gap
#: is not the jaw's
SMILE_GAP = 1.0

AU_KEYS: tuple[str, ...] = tuple(s.key for s in AU_TABLE) + EXTRA_KEYS
AU_INDEX: dict[str, int] = {k: i for i, k in enumerate(AU_KEYS)}
N_AUS = len(AU_KEYS)
#: measure index of each table AU, its sign, its FAPU's measure index
SPEC_MEASURE = np.array([MEASURE_INDEX[s.state] for s in AU_TABLE])
SPEC_SIGN = np.array([s.sign for s in AU_TABLE])
SPEC_FAPU = np.array([MEASURE_INDEX[s.fapu] for s in AU_TABLE])
SPEC_REST_Q = np.array([s.rest_q for s in AU_TABLE])
SPEC_REST_TOL = np.array([s.rest_tol for s in AU_TABLE])
SPEC_REST_BACK = np.array([s.rest_back for s in AU_TABLE])
_FAPU_IDX = np.array([MEASURE_INDEX[n] for n in FAPU_NAMES])
_JAW, _CHIN = MEASURE_INDEX["jaw"], MEASURE_INDEX["chin"]
_SMILES = np.array([MEASURE_INDEX["smileL"], MEASURE_INDEX["smileR"]])
_LAT = (MEASURE_INDEX["lateralL"], MEASURE_INDEX["lateralR"])
_CORNER_L, _CORNER_R = MEASURE_INDEX["cornerL"], MEASURE_INDEX["cornerR"]
_NOSE = (MEASURE_INDEX["cornerNoseL"], MEASURE_INDEX["cornerNoseR"])
_SMILE_L, _SMILE_R = MEASURE_INDEX["smileL"], MEASURE_INDEX["smileR"]


def smile_slopes(shape: np.ndarray) -> tuple[float, float]:
    """How fast each smile state (d(54,33) - d(42,54), R: d(48,33) - d(39,48)) grows as its lip
    corner moves straight outward on ``shape`` ((68, 2) canonical, or (68,) complex): per unit of
    the lateral measure, clamped to [0, 1]."""
    z = as_complex(np.asarray(shape))
    out = []
    for corner, eye, side in ((54, 42, 1.0), (48, 39, -1.0)):
        u_nose, u_eye = z[corner] - z[33], z[corner] - z[eye]
        g = (u_nose / abs(u_nose) - u_eye / abs(u_eye)).real * side if abs(u_nose) and abs(u_eye) else 0.0
        out.append(min(max(float(g), 0.0), 1.0))
    return out[0], out[1]


def states(points: np.ndarray) -> np.ndarray:
    """The Table I states (plus innerBrow, width, jaw) of one shape, ordered as STATE_NAMES."""
    return measure_shape(points)[:len(STATE_NAMES)]


def fapus(points: np.ndarray) -> np.ndarray:
    """The FAPU normalisers (Table II) of a (neutral) shape, ordered as FAPU_NAMES."""
    out: np.ndarray = measure_shape(points)[_FAPU_IDX]
    return out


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
    states: np.ndarray      # (N_MEASURES,) every measure of the neutral (measures.py)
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
        return cls(shape, measure_shape(shape), f)


class AUComputer:
    """Shape -> AU weights vector (order :data:`AU_KEYS`), measured against a rest face.

    Consumes: a NeutralFace and optional D_max overrides ``{AU key: value}``; per frame a
    (68, 2) shape in any position, scale and in-plane rotation (pixels, or frontalised
    millimetres).  The shape is aligned to the rest face by the least-squares similarity
    of the rigid points (:class:`faced.retarget.measures.Measurer`).

    The rest values can be replaced per AU (:meth:`set_rest`, the adaptive neutral does),
    and a dead zone per table AU (in D units, the noise floor) is subtracted before the
    D_max scaling.  Emits: an (N_AUS,) array in [0, 1]; ``last_measures`` keeps the
    frame's measure vector (the adaptive neutral consumes it).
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
        self._dm = np.array([d_max.get(s.key, s.d_max) for s in AU_TABLE])
        self._ex = {k: d_max.get(k, v) for k, v in EXTRA_D_MAX.items()}
        self._n = len(AU_TABLE)
        self._closed = np.array([s.gate == "closed" for s in AU_TABLE])
        self._minus = [(i, AU_INDEX[s.minus]) for i, s in enumerate(AU_TABLE) if s.minus]
        self._i12 = (AU_INDEX["AU12L"], AU_INDEX["AU12R"])
        self._i26, self._i27 = AU_INDEX["AU26"], AU_INDEX["AU27"]
        self._iw, self._im = MEASURE_INDEX["width"], MEASURE_INDEX["mouth"]
        self._smile_gap = SMILE_GAP
        self._i10_12 = ((AU_INDEX["AU10L"], AU_INDEX["AU12L"]), (AU_INDEX["AU10R"], AU_INDEX["AU12R"]))
        self.last_measures = np.zeros(N_MEASURES)
        self.last_raw = np.zeros(len(AU_TABLE))
        #: the displacements from each measure's typical value (the rest's, not the AU's
        #: clamped rest), in D_max units: what the plausibility checks look at
        self.last_dev = np.zeros(len(AU_TABLE))
        #: (k, jaw reference, s): the chin measure is read less k x (jaw - reference), the
        #: smile states plus s x coupling x min(jaw - reference, 0), the lip corners' share of
        #: the jaw's closing (:attr:`faced.retarget.baseline.AdaptiveRest.crosstalk`)
        self.crosstalk = (0.0, 0.0, 0.0)
        #: how far the smile's jaw share applies on this frame, in [0, 1]: the head pose's
        #: familiarity (the jaw measure's pose leakage is unknown at a pose not seen yet)
        self.coupling = 1.0
        self.dead_zone = np.zeros(self._n)
        self._dz_mw = 0.0
        self._dz_parts = (0.0, 0.0)             # the smiles' shared and one-sided parts' (smile_parts.py)
        self._hold = smile_parts.Hold()
        self.set_template(neutral.shape)
        self.set_rest(neutral.states)

    def set_template(self, shape: np.ndarray) -> None:
        """The face whose rigid points every frame is aligned to (canonical frame)."""
        self._measurer = Measurer(shape)
        self._slope = smile_slopes(shape)

    def set_rest(self, rest: np.ndarray, per_au: np.ndarray | None = None,
                 dead_zone: np.ndarray | None = None, width: float | None = None,
                 lateral: tuple[float, ...] | None = None) -> None:
        """Rest values: ``rest`` (N_MEASURES,) for the FAPUs and the width AUs, ``per_au``
        (len(AU_TABLE),) the rest value of each table AU's measure (default: from
        ``rest``), ``dead_zone`` (len(AU_TABLE),) in D units, optionally followed by the
        mouth width's in MW units and the smiles' shared and one-sided parts' in MSN (default: unchanged),
        ``width`` the rest mouth width for narrowing (AU18/AU22) (default: ``rest``'s), ``lateral`` the stretch's (AU20)
        rests, six values: the corners' sideways measures (lateralL, lateralR) and heights (cornerNoseL,
        cornerNoseR, cornerL, cornerR; :attr:`AdaptiveRest.lateral`) (default: ``rest``'s)."""
        rest = np.asarray(rest, dtype=float)
        self._rest = rest
        self._width = width if width is not None else float(rest[MEASURE_INDEX["width"]])
        lat = lateral if lateral is not None else tuple(float(rest[i]) for i in _LAT + _NOSE + (_CORNER_L, _CORNER_R))
        self._base = rest[SPEC_MEASURE] if per_au is None else np.asarray(per_au, dtype=float)
        if dead_zone is not None:
            dz = np.asarray(dead_zone, dtype=float)
            n = len(AU_TABLE)
            if len(dz) > n:
                self._dz_mw = float(dz[n])              # the mouth width's, in MW units
            if len(dz) > n + 2:
                self._dz_parts = (float(dz[n + 1]), float(dz[n + 2]))
            self.dead_zone = dz[:len(AU_TABLE)]
        self._coef = SPEC_SIGN / (rest[SPEC_FAPU] * self._dm)
        self._off = -self._base * self._coef
        self._dev_off = -rest[SPEC_MEASURE] * self._coef
        self._dz_w = self.dead_zone / self._dm
        dm, zw = float(self._dm[list(self._i12)].mean()), float(self._dz_w[list(self._i12)].mean())
        self._dz_parts_w = (self._dz_parts[0] / dm, self._dz_parts[1] / dm, zw)     # (smile_parts.apply's zones)
        mw, msn = float(rest[MEASURE_INDEX["MW"]]), float(rest[MEASURE_INDEX["MSN"]])
        self._mw = mw
        self._narrow_k = 1.0 / (mw * self._ex["AU18"])
        self._funnel_k = 1.0 / (mw * self._ex["AU22"])
        self._wide_k = 1.0 / (2.0 * msn * self._ex["AU20"])
        i15 = (AU_INDEX["AU15L"], AU_INDEX["AU15R"])
        #: the corners' heights at rest (cornerL/R below the lip line, cornerNoseL/R below the nose):
        #: a corner above either is a rise, less the noise floor (the frown's, on cornerL/R), in
        #: template units; and the corners' sideways rests plus theirs (the dimple's, the same measures)
        dz15 = self.dead_zone[list(i15)] * msn
        self._corner = (float(lat[4] - dz15[0]), float(lat[5] - dz15[1]))
        dz14 = self.dead_zone[[AU_INDEX["AU14DL"], AU_INDEX["AU14DR"]]] * mw
        self._lat = (float(lat[0] + dz14[0]), float(lat[1] + dz14[1]))
        self._pull_band = STRETCH_BAND * msn
        self._nose = (float(lat[2] - dz15[0]), float(lat[3] - dz15[1]))
        self._open_k = 1.0 / (msn * FUNNEL_OPEN)
        self._rest_open = rest.item(self._im)

    def __call__(self, shape: np.ndarray) -> np.ndarray:
        return self.values(shape)

    def values(self, shape: np.ndarray, correction: np.ndarray | None = None, t: float | None = None) -> np.ndarray:
        """The AU weights (N_AUS,) in the order of :data:`AU_KEYS`.  ``shape``: (68, 2)
        real, or (68,) complex x + iy; ``correction`` (N_MEASURES,) is subtracted from the
        measures (the head pose's share, :class:`faced.retarget.baseline.AdaptiveRest`); ``t``
        the frame's time in seconds (the smile parts' hold, smile_parts.Hold)."""
        m = self._measurer.measure(as_complex(shape))
        self.last_measures = m
        if correction is not None:
            m = m - correction
        k, ref, ks = self.crosstalk
        if k or ks:
            if correction is None:
                m = m.copy()
            jd = m.item(_JAW) - ref
            m[_CHIN] = m.item(_CHIN) - k * jd
            if ks:
                m[_SMILES] += ks * self.coupling * min(jd, 0.0)
        # the corners' sideways pull beyond STRETCH_RISE x their rise: a stretch, off the smile states
        pull, band, stretch = 0.0, self._pull_band, 0.0
        lat_l = m.item(_LAT[0]) - self._lat[0]
        if lat_l > band:                        # (below the band on both sides: no stretch, most frames)
            lat_r = m.item(_LAT[1]) - self._lat[1]
            if lat_r > band:
                rise_l = max(self._corner[0] - m.item(_CORNER_L), self._nose[0] - m.item(_NOSE[0]), 0.0)
                rise_r = max(self._corner[1] - m.item(_CORNER_R), self._nose[1] - m.item(_NOSE[1]), 0.0)
                # a stretch pulls both corners (one alone: the dimple's); from the band in, whole from twice it
                pull = min(lat_l - STRETCH_RISE * rise_l, lat_r - STRETCH_RISE * rise_r)
                stretch = min(max(pull / band - 1.0, 0.0), 1.0)
                pull *= stretch
        if pull > 0.0:
            if m is self.last_measures:
                m = m.copy()
            m[_SMILE_L] -= self._slope[0] * pull
            m[_SMILE_R] -= self._slope[1] * pull
        scaled = m[SPEC_MEASURE]
        scaled *= self._coef
        raw = scaled + self._off                # = (m - rest) * sign / (FAPU * D_max)
        self.last_raw = raw
        scaled += self._dev_off                 # the same from the measure's typical value
        self.last_dev = scaled
        out = np.empty(N_AUS)
        d = out[:self._n]
        np.subtract(raw, self._dz_w, out=d)
        np.maximum(d, 0.0, out=d)
        np.minimum(d, 1.0, out=d)
        direct = max(d.item(self._i12[0]), d.item(self._i12[1]))     # the corners' own readings
        zp = self._dz_parts_w                   # the corners' shared and one-sided parts (a stretch: its own)
        if zp[0] > 0.0 and (self._hold.active or raw.item(self._i12[0]) + raw.item(self._i12[1]) > 2.0 * zp[0]):
            smile_parts.apply(d, raw, self._i12, zp, self._hold, t, stretch)
        mw_dz = self._dz_mw * self._mw
        width = m.item(self._iw)
        dw = min(width - self._width + mw_dz, 0.0)          # narrowing: below the usual narrowest
        openness = min(max((m.item(self._im) - self._rest_open) * self._open_k, 0.0), 1.0)
        if openness > 0.0:
            d[self._closed] *= 1.0 - openness
        for i, j in self._minus:
            d[i] = max(d.item(i) - d.item(j), 0.0)
        smile = max(d.item(self._i12[0]), d.item(self._i12[1]))
        narrow = min(max(-dw * self._narrow_k, 0.0), 1.0)
        n = self._n
        out[n] = narrow * (1.0 - openness)
        out[n + 1] = min(max(-dw * self._funnel_k, 0.0), 1.0) * openness
        out[n + 2] = wide = min(max(2.0 * pull * self._wide_k - direct, 0.0), 1.0)
        if wide > 0.0:                          # the dimple is the sideways pull the stretch does not explain
            for i, _ in self._minus:
                d[i] = max(d.item(i) - wide, 0.0)
        # the jaw opening: the lips apart *and* the chin dropped, their geometric mean (a smile
        # parts the lips over closed teeth; the chin-nose distance alone moves with the chin's
        # depth and the head's pitch)
        # less the gap the smile parts (SMILE_GAP)
        i26 = self._i26
        g27, k = d.item(self._i27), self._smile_gap
        gap = max(g27 - k * smile, 0.0)
        out[n + 3] = math.sqrt(gap * min(max(raw.item(i26) - self._dz_w.item(i26), 0.0), 1.0))
        # that gap is the upper lip raised off the teeth: AU10 on each side reads at least it
        for i10, i12 in self._i10_12:
            d[i10] = max(d.item(i10), min(g27, k * d.item(i12)))
        return out

    def as_dict(self, values: np.ndarray) -> dict[str, float]:
        return dict(zip(AU_KEYS, values.tolist()))
