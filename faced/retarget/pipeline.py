"""The retargeting pipeline: one :class:`Landmarks` per frame in, one
:class:`RetargetResult` out.

Stages (all prepared at construction): validate -> (mirror) -> head pose (solvePnP) ->
rotation compensation (frontalise) -> rest face (adaptive, or a captured neutral) ->
measures aligned to the rest face -> AU weights (the paper's Tables I and II plus extra
AUs) less the noise floors -> implausible regions held -> gaze -> One Euro smoothing of
AUs, head and gaze -> AU-to-ARKit mapping (or the tracker's learned blendshapes) ->
presence fade.

Usage::

    rt = Retargeter(RetargetOptions())
    res = rt.update(landmarks_or_None, t, frame=bgr_image_or_None)
    rt.calibrate()                     # capture the neutral from the next 20 face frames
    rt.save_neutral(path); rt.load_neutral(path)

Bad input (no face, wrong shape, NaN points, low confidence) never raises: the frame
counts as "no face", a counter goes up and ``result.note`` says why; the output holds
the last values and fades them out.  Not thread-safe: one thread owns a Retargeter;
``calibrate()`` only sets a flag and may be called from another thread.
"""

from __future__ import annotations


import numpy as np

from faced import channels
from faced.errors import DeviceError, SourceError
from faced.retarget import action_units as au
from faced.retarget.filters import Presence, SmallOneEuro
from faced.retarget.gaze import GAZE_PARALLAX, GazeEstimator, GazeJitter, GazeRest, head_relative
from faced.retarget.pose_window import FAMILIAR
from faced.retarget.checks import InputCauses, is_dark, mirror_landmarks, validate
from faced.retarget.contour import ContourSmile, generic_pitch_per_lift
from faced.retarget.depth import DepthLearner, with_depth
from faced.retarget.learned import LearnedChannels
from faced.retarget.mapping import Mapping, load_mapping
from faced.retarget.regions import RegionGuard, TrackerFilter
from faced.retarget.rest_stage import WARM_UP, RestStage, shape_grid
from faced.retarget.neutral import NeutralTracker
from faced.retarget.output import ResultBuilder
from faced.retarget.pose import PoseSolver, personal_model
from faced.retarget.options import RetargetOptions
from faced.retarget.types import Landmarks, RetargetResult

__all__ = ["Retargeter", "mirror_landmarks", "WARM_UP"]

_N = au.N_AUS
_HEAD = slice(_N, _N + 3)
_NV = _N + 3            # the main filtered vector: AUs, then head angles
_BLINK = (au.AU_INDEX["AU43L"], au.AU_INDEX["AU43R"])
_DEPTH_FROM_DEG = 8.0   # only turned views (|yaw| or |pitch| above this) teach the depths


class Retargeter:
    """Landmarks -> action units -> ARKit weights, head pose and gaze.

    ``options``: :class:`RetargetOptions`; ``mapping``: a :class:`Mapping` to use instead of loading
    ``options.mapping``.  Raises ConfigError for an unknown mapping, DeviceError without OpenCV (head pose).
    """

    def __init__(self, options: RetargetOptions | None = None, mapping: Mapping | None = None) -> None:
        o = self.options = options or RetargetOptions()
        self._contour = ContourSmile()        # the smile's share of the jaw contour (round 17)
        self._nod = 0.0                       # its pitch on this frame, taken off the published head
        self._par_pose: tuple[float, float] | None = None     # the parallax's (yaw, pitch): the last good pose
        self._pitch_per_lift: float | None = None     # the solve's, once it solves (needs OpenCV)
        if mapping is None and o.mapping_table:
            mapping = Mapping("inline", {k: dict(v) for k, v in o.mapping_table.items()})
        self.mapping = mapping or load_mapping(o.mapping)
        self._map = self.mapping.compile()
        self._d_max = dict(o.d_max)
        unknown = sorted(set(self._d_max) - set(au.AU_KEYS))
        if unknown:
            raise SourceError(f"d_max: unknown AU keys {unknown}; known: {', '.join(au.AU_KEYS)}")
        bad = {k: v for k, v in self._d_max.items() if not v > 0}
        if bad:
            raise SourceError(f"d_max: values must be > 0; got {bad}")
        self._pose = None
        if o.pose.enabled or o.compensate_rotation:
            try:
                self._pose = PoseSolver(o.pose.focal)
            except ImportError as err:
                raise DeviceError(
                    "head pose needs OpenCV (pip install opencv-contrib-python-headless); or set "
                    "pose.enabled = false and compensate_rotation = false") from err
        self._gaze = GazeEstimator(o.gaze) if o.gaze.enabled else None
        self._neutral = NeutralTracker(o.neutral, frontal=o.compensate_rotation and self._pose is not None)
        self._aus: au.AUComputer | None = None
        self._personalised = False
        self._filter = TrackerFilter(o.filters)       # (the frame's tracker picks the settings)
        f = o.filters
        self._presence = Presence(f.min_confidence, f.full_confidence, f.fade_in_ms / 1000.0, f.fade_out_ms / 1000.0)
        self._last = np.zeros(_NV)
        g = o.filters.gaze
        self._gaze_filter = SmallOneEuro(4, g.min_cutoff, g.beta, g.d_cutoff)
        self._last_gaze = np.full(4, np.nan)
        self._gaze_in: list[float] | None = None
        self._gaze_rest = GazeRest(source="iris")          # the adaptive neutral's gaze (gaze.py)
        g_o = o.gaze
        self._gaze_jitter = GazeJitter() if max(g_o.noise_floor, g_o.iris_noise_floor) > 0 else None
        self._calibrate_requested = False
        self._rest = RestStage(o)         # warm-up, adaptive rest, noise floor
        r = o.robust
        self._guard = RegionGuard(r.limit, r.hold_ms / 1000.0, r.fit_spread_limit, r.fit_spread_frames,
                                  r.fit_spread_release) if r.plausibility else None
        self._learned = LearnedChannels(o.method, o.learned_channels, o.filters) if o.method != "aus" else None
        self._output = ResultBuilder(o, self._map, self._learned)
        self._causes = InputCauses()          # keeps the previous frame's points
        self._fresh_t: float | None = None    # media time of the last frame whose points changed
        self._learn = True                    # the frame may teach the rest, depths, contour
        self._was_stale = False               # the face was stale when last measured (kept over a loss)
        self._depth: DepthLearner | None = None
        self._turned = 0
        self._face_model: np.ndarray | None = None     # the tracker's own 3D face (depth.with_depth)
        self._counters: dict[str, int] = {}
        self._implausible: tuple[str, ...] = ()        # the frame's held regions (RetargetResult)
        self._note_load = ""
        if o.neutral.load_at_start:
            try:
                if self._neutral.load():
                    self._set_neutral_computer()
            except SourceError as err:
                self._count("neutral_load_errors")
                self._note_load = str(err)

    # ---- construction helpers -----------------------------------------------------------
    def _set_neutral_computer(self) -> None:
        face = self._neutral.face
        assert face is not None
        self._note_load = ""
        self._rest.use_neutral()
        self._aus = au.AUComputer(face, self._d_max)
        if (self._pose is not None and self.options.pose.personalise and self._neutral.frontal
                and (self.options.neutral.mode != "auto" or not self._personalised)):
            # auto mode refreshes the neutral every few frames: personalise once
            self._personalise(face.shape)

    def _personalise(self, shape: np.ndarray) -> None:
        assert self._pose is not None
        model = with_depth(personal_model(shape), self._face_model)
        self._pose.set_model(model)
        self._personalised = True
        self._depth = DepthLearner(model) if self.options.pose.learn_depth else None

    def _count(self, name: str) -> None:
        self._counters[name] = self._counters.get(name, 0) + 1

    # ---- public API ---------------------------------------------------------------------
    @property
    def counters(self) -> dict[str, int]:
        """frames, faces, no_face, bad_shape, nonfinite, low_confidence, pose_failed,
        neutral_rejected, neutral_save_errors ..."""
        return dict(self._counters)

    @property
    def load_error(self) -> str:
        """Why the saved neutral could not be loaded at start ("" when it was, or none existed)."""
        return self._note_load

    @property
    def calibrated(self) -> bool:
        return self._aus is not None

    @property
    def neutral(self) -> NeutralTracker:
        return self._neutral

    @property
    def outputs(self) -> tuple[str, ...]:
        """ARKit channels this pipeline drives (the mapping's, plus eyeLook* with gaze)."""
        names = set(self._map.names)
        if self._learned is not None:
            names = set(self._learned.names) | (set() if self._learned.method == "learned" else names)
        if self._gaze is not None:
            names |= {n for n in channels.ARKIT_NAMES if n.startswith("eyeLook")}
        return tuple(n for n in channels.ARKIT_NAMES if n in names)

    def calibrate(self) -> None:
        """Re-capture the neutral face from the next ``neutral.frames`` face frames."""
        self._calibrate_requested = True

    def save_neutral(self, path: str | None = None) -> str:
        """Write the neutral face (default: the per-user file); returns the path."""
        return str(self._neutral.save(path))

    def load_neutral(self, path: str | None = None) -> bool:
        """Load a neutral face; False if the file does not exist (SourceError if bad)."""
        if not self._neutral.load(path):
            return False
        self._set_neutral_computer()
        return True

    def set_neutral(self, points: np.ndarray, frame_size: tuple[int, int] = (640, 480)) -> None:
        """Use the given pixel landmarks as the neutral face (tests, tools)."""
        shape, angles, _ = self._normalised(np.asarray(points, dtype=float), frame_size, None)
        if shape.ndim == 1:
            shape = shape.view(np.float64).reshape(-1, 2)
        self._neutral.set_shape(shape, angles)
        self._set_neutral_computer()

    def update(self, lm: Landmarks | None, t: float, frame: np.ndarray | None = None) -> RetargetResult:
        """Process one frame.  ``lm`` None means no face; ``frame`` (BGR uint8 image) is
        used only for pupil localisation when ``lm.iris`` is None."""
        self._count("frames")
        self._implausible = ()
        o = self.options
        if self._calibrate_requested:
            self._calibrate_requested = False
            self._neutral.recapture()
            self._contour.reset()
        note, measured = self._validate(lm)
        stale = False
        if measured:
            assert lm is not None
            frozen = self._check_input(lm, frame)
            self._learn = not frozen
            if not frozen or self._fresh_t is None or t < self._fresh_t:     # (media time restarted)
                self._fresh_t = t
                self._was_stale = self._was_stale and frozen
            elif o.robust.freeze_ms > 0 and (t - self._fresh_t) * 1000.0 > o.robust.freeze_ms:
                stale, measured, self._was_stale = True, False, True
                note = (f"frozen input: the same points for {t - self._fresh_t:.1f} s (longer than "
                        f"robust.freeze_ms = {o.robust.freeze_ms:g}); fading to rest")
                self._count("frozen_stale")
        if measured:
            assert lm is not None
            try:
                note, vec = self._measure(lm, frame, t)
            except SourceError as err:         # degenerate geometry in this frame
                self._count("degenerate")
                note, vec = str(err), None
        else:
            vec = None
            if not stale and is_dark(frame):   # why there is no face: counted by cause too (a stale
                self._count("dark_frames")    # face's frame was counted with its causes)
        conf = float(lm.confidence) if (vec is not None and lm is not None) else None
        strength = self._presence.update(conf, t)
        smooth = self.options.filters.enabled
        if vec is not None:
            self._count("faces")
            tracker = lm.extra.get("tracker", "") if lm is not None and lm.extra else ""
            self._last = self._filter(vec, t, finite=True, tracker=tracker) if smooth else vec
            g = self._gaze_in
            if g is not None:
                g_a = np.array(g)         # unfiltered, a NaN (a hidden pupil) keeps the last, as the filter does
                self._last_gaze = self._gaze_filter(g, t) if smooth else np.where(np.isnan(g_a), self._last_gaze, g_a)
            if self._learned is not None and lm is not None and not self._learned.update(lm.blendshapes, t):
                self._count("no_learned_blendshapes")
                note = note or (f"method {o.method!r} needs a tracker with learned blendshapes "
                                "(tracker = \"mediapipe\"); using action units")
        else:
            if self._pose is not None:
                self._pose.reset()
            self._rest.lost()                     # (the noise floor's pairs, a retake's frames)
            self._par_pose = None
            if self._gaze_jitter is not None:
                self._gaze_jitter.reset_pairs()
            if not self._was_stale:               # (a stale face is still compared with its points,
                self._causes.reset()              # also over a loss: the same points are still frozen)
                self._fresh_t = None
        if vec is None and strength <= 0.0:
            if self._guard is not None:
                self._guard.reset()
            if self._learned is not None:
                self._learned.reset()
            self._filter.reset()
            self._gaze_filter.reset()
            self._last_gaze = np.full(4, np.nan)
        return self._result(strength, t, vec is not None, note)

    # ---- stages -------------------------------------------------------------------------
    def _validate(self, lm: Landmarks | None) -> tuple[str, bool]:
        counter, note = validate(lm, self.options.filters.min_confidence)
        if counter:
            self._count(counter)
        return note, not counter

    def _check_input(self, lm: Landmarks, frame: np.ndarray | None) -> bool:
        """Count what the input looks like (faced process and the status report causes);
        True when the points are the previous frame's again (``frozen_frames``)."""
        frozen = False
        for cause in self._causes(lm, frame):
            self._count(cause)
            frozen = frozen or cause == "frozen_frames"
        return frozen

    def _normalised(self, pts: np.ndarray, frame_size: tuple[int, int],
                    tracker_pose: tuple[float, float, float] | None) -> tuple[np.ndarray, tuple, bool]:
        """(shape for AU measurement, head angles, pose solved?)."""
        o = self.options
        self._nod = 0.0
        est = self._pose.solve(pts, frame_size) if self._pose is not None else None
        if est is None and self._pose is not None:
            self._count("pose_failed")
        if (o.pose.prefer_tracker or not o.pose.enabled) and tracker_pose is not None:
            angles = tuple(float(v) for v in tracker_pose)
        elif not o.pose.enabled:
            angles = (0.0, 0.0, 0.0)          # solvePnP ran only for rotation compensation
        elif est is not None:
            angles = est.angles
            if self._face_model is None:      # dlib's contour; MediaPipe's mesh is not lifted
                if self._pitch_per_lift is None:
                    self._pitch_per_lift = generic_pitch_per_lift()
                self._nod = self._contour(pts, self._learn) * self._pitch_per_lift
        elif tracker_pose is not None:
            angles = tuple(float(v) for v in tracker_pose)
        else:
            angles = (0.0, 0.0, 0.0)
        turned = est is not None and self._learn and max(abs(est.angles[0]), abs(est.angles[1])) > _DEPTH_FROM_DEG
        if turned:                                                # one turned frame in 3 is plenty
            self._turned += 1
            turned = self._turned % 3 == 0
        if est is not None and turned and self._learn and self._depth is not None and self._depth.add(
                pts, est.r_cam, est.t, est.k, *self._rest.at_rest(self._last)):
            assert self._pose is not None
            self._pose.set_model(self._depth.model, keep_track=True)
        if o.compensate_rotation and est is not None and abs(est.angles[0]) < 75 and abs(est.angles[1]) < 75:
            assert self._pose is not None                # (68,) complex; AUComputer takes it as is
            shape = self._pose.frontalise(pts, est)
        else:
            shape = pts
        return shape, angles, est is not None

    def _measure(self, lm: Landmarks, frame: np.ndarray | None, t: float) -> tuple[str, np.ndarray]:
        o = self.options
        pts = lm.points.astype(float, copy=False)
        iris = lm.iris
        self._face_model = lm.extra.get("face_model", self._face_model) if lm.extra else self._face_model
        if o.mirrored:
            pts = mirror_landmarks(pts, int(lm.frame_size[0]))
            if iris is not None:
                iris = np.asarray(iris, dtype=float)[::-1].copy()
                iris[:, 0] = (lm.frame_size[0] - 1) - iris[:, 0]
            if frame is not None:
                frame = frame[:, ::-1]
        shape, angles, solved = self._normalised(pts, lm.frame_size, lm.pose)
        offsets = self._gaze.offsets(pts, iris, frame) if self._gaze is not None else None
        pupils = offsets is not None and (self._gaze is not None and self._gaze.found
                                          or bool(lm.extra and lm.extra.get("pupils")))    # (found pupils replayed)
        if offsets is not None:     # the eye's rotation in the head, as ARKit's eyeLook* (round 34)
            if solved or lm.pose is not None or self._par_pose is None:    # (failed: the last; gaze.parallax)
                self._par_pose = (angles[0], angles[1] - self._nod if lm.pose is None else float(lm.pose[1]))
            offsets = head_relative(offsets, *self._par_pose, GAZE_PARALLAX["pupil" if pupils else "iris"])
        note = ""
        if self._neutral.capturing:
            shape2 = shape.view(np.float64).reshape(-1, 2) if shape.ndim == 1 else shape
            if self._neutral.add(shape2, angles, offsets, t):
                self._set_neutral_computer()
                if o.neutral.save_on_capture and o.neutral.mode in ("first", "adaptive"):
                    try:
                        self._neutral.save()
                    except SourceError as err:
                        self._count("neutral_save_errors")
                        note = str(err)
            elif self._neutral.last_error:
                self._count("neutral_rejected")
                note = self._neutral.last_error
                self._neutral.last_error = ""
        if (self._aus is None or self._rest.retaking) and self._rest.mode and self._neutral.face is None:
            self._warm_up(shape, angles, offsets)
        if self._aus is not None:
            ad = self._rest.adaptive
            near = ad.near(angles) if ad is not None else None
            if near is not None:        # the smile's jaw share waits for a familiar head pose
                self._aus.coupling = min(near / FAMILIAR, 1.0)
            values = self._aus.values(shape, ad.correction(angles) if ad is not None else None, t)
            if ad is not None:
                ad.hold(values, angles, near)
            self._rest.feed(self._aus, angles, shape_grid(lm, pts, shape), learn=self._learn)
            if self._guard is not None:
                spread = lm.extra.get("fit_spread") if lm.extra and self._learn else None    # (repeated: not new)
                values, bad = self._plausible(values, t, spread)
                note = note or bad
            self._rest.cues = (self._implausible, self._aus.last_measures, values)    # for RestStage.at_rest
        else:
            values = np.zeros(_N)
            done, need = (self._rest.warming, WARM_UP) if self._rest.mode else self._neutral.progress
            note = note or f"calibrating {done}/{need}"
            if self._note_load:
                note += f" (saved neutral not used: {self._note_load})"
        if o.pose.relative_to_neutral and self._aus is not None:
            angles = tuple(a - b for a, b in zip(angles, self._neutral.pose.tolist()))
        if self._nod:           # after the measures: the smile's contour lift off the head only
            angles = (angles[0], angles[1] - self._nod, angles[2])
        vec = np.empty(_NV)
        vec[:_N] = values
        vec[_N:] = angles
        self._gaze_in = None
        if offsets is not None and self._gaze is not None:
            held = (values[_BLINK[0]] > o.gaze.blink_hold, values[_BLINK[1]] > o.gaze.blink_hold)   # lid over the pupil
            open_eyes = not (held[0] or held[1])
            rest = self._gaze_rest
            rest.use_prior("pupil" if pupils else "iris")
            if open_eyes and self._learn:   # (a repeated frame teaches nothing)
                rest.add(offsets)    # (the prior's place at the usual pose: review 12)
            ref = self._neutral.gaze
            if rest.neutral is not None and (self._aus is None or self._rest.adaptive is not None):
                ref = rest.neutral          # where they look most (and before any neutral: so far)
            elif self._aus is None:
                ref = np.zeros((2, 2))
            jit = self._gaze_jitter
            k = o.gaze.noise_floor if pupils else o.gaze.iris_noise_floor
            g = self._gaze.angles(offsets, ref, jit.dead_zone(k) if jit and k > 0 else None, held, t, pupils)
            if jit is not None:                      # the source's jitter, when it has a dead zone
                if open_eyes and k > 0:
                    if self._learn:
                        jit.add(offsets)
                else:
                    jit.reset_pairs()
            self._gaze_in = g
        elif self._gaze_jitter is not None:
            self._gaze_jitter.reset_pairs()
        return note, vec

    def _warm_up(self, shape: np.ndarray, angles: tuple[float, ...],
                 offsets: np.ndarray | list[tuple[float, float]] | None) -> None:
        """Adaptive neutral: the first WARM_UP face frames give the person's rigid template
        (their median), the personalised pose model and the first rest window (RestStage);
        again nearer the front when the first were turned or pitched (RestStage.collect)."""
        try:
            got = self._rest.collect(shape, angles, offsets)
        except SourceError as err:
            self._count("neutral_rejected")
            self._neutral.last_error = str(err)
            return
        if got is None:
            return
        face, self._neutral.pose, self._neutral.gaze, warm, warm_angles = got
        if self._pose is not None and self.options.pose.personalise and self._neutral.frontal:
            self._personalise(face.shape)
        self._aus = self._rest.start(face, warm, warm_angles, self._d_max)

    def _plausible(self, values: np.ndarray, t: float, spread: tuple[float, ...] | None) -> tuple[np.ndarray, str]:
        comp = self._aus
        assert comp is not None and self._guard is not None
        values, names = self._guard.frame(values, comp.last_dev, comp._dm, comp.last_measures, comp._rest, t, spread)
        for n in names:
            self._count(f"implausible_{n}")
        self._implausible = tuple(names)
        return values, ("implausible shape (held, fading to rest): " + ", ".join(names)) if names else ""

    def _result(self, strength: float, t: float, face: bool, note: str) -> RetargetResult:
        gaze = self._last_gaze if self._gaze is not None and (face or strength > 0) else None
        res = self._output(self._last, gaze, strength, t, face, self._aus is not None, note)
        res.implausible = self._implausible
        return res
