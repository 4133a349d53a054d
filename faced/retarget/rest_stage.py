"""The pipeline's rest stage: the adaptive neutral's warm-up, the rest window and the noise
floor, fed once per measured frame.

:class:`RestStage` collects the first :data:`WARM_UP` face frames of an adaptive start
(:meth:`RestStage.collect`: the person's rigid template is their median; a warm-up away from
the front is taken again once the head is held calm nearer it), starts the
:class:`~faced.retarget.baseline.AdaptiveRest` on them (:meth:`RestStage.start`), then
feeds every measured frame to the rest and to the :class:`~faced.retarget.noise.NoiseFloor`
and hands the refreshed rest values and dead zones to the AU computer
(:meth:`RestStage.feed`).  It also tells the depth learner whether the last measured frame
was at rest (:meth:`RestStage.at_rest`).  Used by :class:`faced.retarget.pipeline.Retargeter`.

Pure module: numpy only.
"""

from __future__ import annotations

import math

import numpy as np

from faced.retarget.types import Landmarks

from faced.retarget import action_units as au
from faced.retarget.baseline import AdaptiveRest
from faced.retarget.noise import NoiseFloor
from faced.retarget.options import RetargetOptions
from faced.retarget.regions import region_of

__all__ = ["RestStage", "WARM_UP", "OFF_FRONT", "NEARER", "RETAKE_FRAMES", "RETAKE_WITHIN", "MOVED", "NEARER_MIN",
           "shape_grid", "template_from"]

WARM_UP = 10            # adaptive neutral: face frames before the first weights
#: A warm-up whose median head pose is more than OFF_FRONT degrees from the front (hypot(yaw,
#: pitch) of the solved pose: at yaw = pitch = 0 the frontalisation needs no depths) is taken
#: again (:meth:`RestStage.collect`) once the head is held, calm, for RETAKE_FRAMES frames in a row
#: at a pose nearer the front than the template's by NEARER degrees, within RETAKE_WITHIN measured
#: frames of the first weights.  Frontal faces read 4-6 deg on the real clips and the canonical
#: face (the generic model's own offsets), looking down 15 deg 9.4.  NEARER is above a held head's
#: wobble (+-2 deg) and below what looking down 15 deg and then up reads on the canonical face
#: (9.4 -> 5.2); RETAKE_FRAMES above the smile's own-samples count (baseline._SMILE_MIN: with 10
#: the new rest's smile is the prior's for half a second, 0.27-0.34 on the canonical face);
#: docs/fidelity.md, round 27.  A first template within OFF_FRONT is taken again too where the
#: head is held MOVED degrees up (pitch) from the template's own pose and NEARER_MIN nearer the
#: front (:meth:`RestStage._nearer`): on the canonical face the front reads (4.2, 3.1), 5.2 deg, and
#: looking down 10-12 deg (6.2-7.5) is 7-9 deg below it, which hypot hides.  MOVED is above a held
#: head's wobble (+-2 deg: 1 retakes a head held 12 deg down on it) and below looking down 10 deg and
#: up (8 misses it); NEARER_MIN keeps a frontal template when the head looks up later; round 33.  Up
#: only, and NEARER not for these (review 8): a glance at the desk or to the side from a frontal
#: start is MOVED from it and 3 deg nearer the model's front too, on the side its offsets are not on.
OFF_FRONT = 8.0
NEARER = 3.0
RETAKE_FRAMES = 20
RETAKE_WITHIN = 1800
MOVED = 6.0
NEARER_MIN = 0.5
_MOUTH = np.array([i for i, k in enumerate(au.AU_KEYS) if region_of(k) == "mouth"])
_LID_AUS = np.array([au.AU_INDEX[k] for k in ("AU43L", "AU43R", "AU5L", "AU5R")])
_JAW = np.array([au.AU_INDEX["AU27"]])     # lips apart: the jaw is open (AU26 alone reads the chin's depth error)
_LOWERED = np.array([au.AU_INDEX["AU4L"], au.AU_INDEX["AU4R"]])     # the brows lowered (a frown)


def template_from(shapes: list[np.ndarray]) -> au.NeutralFace:
    """The person's rigid template: the per-coordinate median of ``shapes`` ((68,) complex),
    each put in the canonical frame and aligned to the first.  SourceError if degenerate."""
    canon = [au.canonical(np.stack([z.real, z.imag], axis=1)) for z in shapes]
    canon = [au.align_to(c, canon[0]) for c in canon]
    return au.NeutralFace.from_shape(np.median(canon, axis=0))


def shape_grid(lm: Landmarks, pts: np.ndarray, shape: np.ndarray) -> float:
    """The grid the tracker rounded the points to (``extra["grid_px"]``, frame pixels) in
    the measured shape's units (the frontalised shape is in millimetres: scaled by the
    eye-corner distance's ratio); 0 for unrounded points.  For :meth:`RestStage.feed`."""
    g = lm.extra.get("grid_px") if lm.extra else None
    if not g:
        return 0.0
    d_px = math.hypot(pts.item(90) - pts.item(72), pts.item(91) - pts.item(73))     # points 45 and 36
    if shape.ndim == 1:
        d = abs(shape.item(45) - shape.item(36))
    else:
        d = math.hypot(shape.item(90) - shape.item(72), shape.item(91) - shape.item(73))
    return float(g) * d / d_px if d_px > 0 else 0.0


class RestStage:
    """Warm-up, adaptive rest and noise floor of one :class:`Retargeter` (module doc)."""

    def __init__(self, options: RetargetOptions) -> None:
        self.adaptive: AdaptiveRest | None = None
        #: the neutral is estimated while the face is used (``neutral.mode = "adaptive"``)
        self.mode = options.neutral.mode == "adaptive"
        self._neutral = options.neutral
        self._warm: list[np.ndarray] = []
        self._extra: list[tuple[np.ndarray, np.ndarray]] = []
        r = options.robust
        self.noise = NoiseFloor(r.noise_floor, r.noise_prior_px) if r.noise_floor > 0 else None
        self._since = 0
        self._retake = 0         # measured frames left in which the warm-up may be taken again
        self._off = 0.0          # the template's head pose's angle from the front (degrees)
        self._at = (0.0, 0.0)    # the template's head pose (yaw, pitch; degrees)
        #: warm-ups taken again nearer the front (:meth:`collect`)
        self.retakes = 0
        #: the last measured frame's held regions, measures and AU values (:meth:`at_rest`)
        self.cues: tuple[tuple[str, ...], np.ndarray, np.ndarray] | None = None

    @property
    def warming(self) -> int:
        """Warm-up frames collected so far."""
        return len(self._warm)

    @property
    def retaking(self) -> bool:
        """The warm-up may still be taken again nearer the front (:meth:`collect`)."""
        return self._retake > 0

    def use_neutral(self) -> None:
        """A captured or loaded neutral replaces the adaptive rest: dead zones from the first
        measured frame on."""
        self.adaptive = None
        self._since = 10
        self._retake = 0

    def lost(self) -> None:
        """No face this frame: the noise floor's frame pairs end, and so do the retake's frames
        "in a row" (the head comes back at a pose of its own, solved afresh).  The first warm-up
        keeps its frames: a flickering start still has weights within its first second or so
        (docs/fidelity.md, round 27)."""
        if self.noise is not None:
            self.noise.reset_pairs()
        if self.adaptive is not None:
            self._warm.clear()
            self._extra.clear()

    def collect(self, shape: np.ndarray, angles: tuple[float, ...],
                offsets: np.ndarray | list[tuple[float, float]] | None
                ) -> tuple[au.NeutralFace, np.ndarray, np.ndarray, list[np.ndarray], list[np.ndarray]] | None:
        """One warm-up frame; after :data:`WARM_UP` of them (the list starts again): the
        person's rigid template (their median), the median head pose and gaze offsets (people
        look at their screen and hold their head as usual most of the time), the frames and
        their angles.  None before; SourceError when the template is degenerate.

        Once started (:attr:`retaking`), the same again from RETAKE_FRAMES frames in a row held
        nearer the front (NEARER) and calm (:meth:`_calm`): a template frontalised from a turned or
        pitched head with the model's depths (not the person's) is off by what those depths lack,
        and the rests learned on it with it (docs/fidelity.md, round 27)."""
        if self.adaptive is not None:
            self._retake -= 1
            if self._retake <= 0 or not self._nearer(angles) or not self._calm():
                self._warm.clear()
                self._extra.clear()
                return None
        z = shape if shape.ndim == 1 else au.as_complex(shape)
        self._warm.append(np.array(z))
        self._extra.append((np.asarray(angles, dtype=float),
                            np.zeros((2, 2)) if offsets is None else np.asarray(offsets, dtype=float)))
        if len(self._warm) < (WARM_UP if self.adaptive is None else RETAKE_FRAMES):
            return None
        warm, self._warm = self._warm, []
        extra, self._extra = self._extra, []
        face = template_from(warm)
        pose = np.median([e[0] for e in extra], axis=0)
        self._off = math.hypot(pose[0], pose[1])
        self._at = (pose.item(0), pose.item(1))
        if self.adaptive is None:
            self._retake = RETAKE_WITHIN
        else:
            self.retakes += 1
            if self._off <= OFF_FRONT:
                self._retake = 0
        return (face, pose, np.median([e[1] for e in extra], axis=0),
                warm, [e[0] for e in extra])

    def _nearer(self, angles: tuple[float, ...]) -> bool:
        """The frame's head pose is one to take the template again at: NEARER degrees nearer the
        front than the template's; or, for a first template within OFF_FRONT (where the generic
        model's own offsets, 4-6 deg, hide a pitch of 10-12 deg in hypot), MOVED degrees up (pitch)
        from the template's pose and nearer the front (NEARER_MIN), and only that: the head that
        looked down comes up.  A frontal start's glance down or to the side is neither, though it
        can be MOVED from it and NEARER nearer the model's front (review 8)."""
        near = math.hypot(angles[0], angles[1])
        if self._off > OFF_FRONT:
            return near <= self._off - NEARER
        return near <= self._off - NEARER_MIN and angles[1] - self._at[1] >= MOVED

    def _calm(self) -> bool:
        """The last measured frame looks calm enough to be taken as the template: no region held,
        not a smile by the absolute cue (AdaptiveRest.smiling), the lips not apart, the brows not
        lowered.  (The brows' raise is not looked at: it is what a pitched template reads.)"""
        cues, ad = self.cues, self.adaptive
        if cues is None or ad is None:
            return True
        held, m, values = cues
        return (not held and not ad.smiling(m) and values.item(_JAW[0]) < 0.1
                and bool((values[_LOWERED] < 0.1).all()))

    def start(self, face: au.NeutralFace, warm: list[np.ndarray], angles: list[np.ndarray],
              d_max: dict[str, float]) -> au.AUComputer:
        """The AU computer on ``face`` with the adaptive rest started on the warm-up frames."""
        comp = au.AUComputer(face, d_max)
        n = self._neutral
        self.adaptive = AdaptiveRest(face.shape, comp._dm, window=n.adaptive_window, tolerance=n.adaptive_tolerance)
        for w, a in zip(warm, angles):
            comp.values(w)
            self.adaptive.add(comp.last_measures, tuple(a))
        ad = self.adaptive
        comp.set_rest(ad.rest, ad.per_au, width=ad.width, lateral=ad.lateral)
        self._since = 10
        return comp

    def feed(self, comp: au.AUComputer, angles: tuple, grid_px: float = 0.0, learn: bool = True) -> None:
        """Feed the frame's measures to the adaptive rest and the noise floor (``grid_px``:
        the grid the tracker rounded the points to, in the measured shape's units,
        NoiseFloor.add); refresh both.  ``learn`` False (a repeated frame: the same points
        again) keeps the frame out of both: the rest window would take a frozen picture for
        the person's rest, and the floor would read the pose's settling as the jitter."""
        m = comp.last_measures
        changed = self.adaptive.add(m, angles) if self.adaptive is not None and learn else False
        if self.noise is not None and learn:    # (a repeated frame's measures still move a little
            self.noise.add(m, comp._measurer.scale, grid_px)    # with the pose's tracking: no jitter)
        self._since += 1
        if changed or self._since >= 10:
            self._since = 0
            ad = self.adaptive
            rest, per_au = (ad.rest, ad.per_au) if ad is not None else (comp.neutral.states, None)
            dz = self.noise.dead_zone(rest) if self.noise is not None else None
            comp.set_rest(rest, per_au, dz, ad.width if ad is not None else None,
                          ad.lateral if ad is not None else None)
            if ad is not None:
                comp.crosstalk = ad.crosstalk

    def at_rest(self, last: np.ndarray) -> tuple[bool, bool, bool]:
        """(mouth, jaw, lids) at rest on the last measured frame, for the depth learner: no
        mouth AU of ``last`` (the filtered output) above 0.05, not held and not a smile by
        the absolute cue (AdaptiveRest.smiling; a held mouth fades to rest while the hand is
        still there); the lips apart below 0.05 for the jaw; the lids not held and no lid AU
        above 0.05 (docs/fidelity.md, round 6)."""
        mouth = bool((last[_MOUTH] < 0.05).all())
        jaw = bool((last[_JAW] < 0.05).all())
        cues, ad = self.cues, self.adaptive
        if cues is None:
            return mouth, jaw, True
        held, m, values = cues
        if mouth or jaw:
            busy = "mouth" in held or (ad is not None and ad.smiling(m))
            mouth, jaw = mouth and not busy, jaw and not busy
        lids = not ("eyeL" in held or "eyeR" in held or bool((values[_LID_AUS] > 0.05).any()))
        return mouth, jaw, lids
