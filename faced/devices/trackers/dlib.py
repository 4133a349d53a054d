"""The default tracker: dlib's HOG face detector and 68-point shape predictor.

Consumes BGR (or grey) frames in capture order; emits :class:`Landmarks` (68 iBUG points in
pixels, a confidence, ``extra`` with the tracker name, the number of faces seen at the
last detection and whether this frame ran a detection).

Tracking strategy (detection costs ~10x a fit):

* **Detect only when the face is lost.**  Detection runs on a copy of the frame resized
  to ``detect_widths[k]`` pixels wide: downscaled for large frames, *upscaled* for small
  ones (HOG finds faces of ~80 px and more, so a 176x144 video needs the upscale).
  Consecutive misses cycle through ``detect_widths`` so a small far face is found too.
* **Otherwise fit inside a box from the previous landmarks**, placed relative to the
  landmarks the way the detector placed its box at the last detection (learned at
  each detection, so the predictor sees the boxes it was trained on).
* **Verify only when the fit is doubtful**, never on a timer.  Every fit is scored by
  :func:`fit_doubt` from what the fit itself shows: how far the 68 points moved
  non-rigidly since the previous frame, how far the fitted face left the box it was
  fitted in, and how well a 16x16 thumbnail of the face box correlates with the
  previous frame's (a scene cut, the face left) and with the one taken when the face
  was last confirmed by the detector (a slow drift off the face).  A score >= 1 runs a
  detection on a small crop around the face (then, if that fails, on the whole frame);
  a found face re-boxes the fit and refreshes the confirmation.  A doubtful frame whose
  check fails keeps its landmarks at half confidence; ``max_misses`` failed checks in a
  row drop the face.  So a face whose previous fit was good is never dropped on one
  frame (only a fit outside the frame, repeated failed checks, or a box flat for more
  than ``flat_frames`` frames drop it: over black frames the face is not there, and is
  looked for where it was, so it comes back with the same fit as if never gone).
  ``verify_every`` (0, off) adds a timer on top for those who want one.
* **A fit-quality cue** (``mirror_fit = "check"``, :mod:`.mirror_fit`): on one tracked
  frame in ``mirror_every`` (every frame once a mouth value is above ``spread_alert``,
  until ``alert_samples`` in a row are not) the model also fits the mirrored crop; the two fits' per-region
  disagreement goes to ``extra["fit_spread"]`` (the retargeting holds a mouth the model
  cannot explain: a hand over it).  The landmarks stay the single fit's.  With the
  compiled fit the mirrored crop is read in place, and the mirrored fit stops after
  ``mirror_stop_stage`` of the 15 stages when the mouth disagrees by less than
  ``mirror_stop_below`` with the single fit after as many (a clean face: about half the
  samples of a clean clip, docs/fidelity.md "Session 12").
* Several faces: the largest is followed; ``stats.several_faces`` counts the detections
  that saw more than one, and ``extra["faces"]`` says how many.

Confidence (the predictor has no score): the logistic of the detector score of the
latest detection or check, ``1 / (1 + exp(-3 (score + 0.6)))`` (0.71 at score -0.3),
times ``exp(-(d / stability_scale)^2)``, ``d`` the mean non-rigid change of the points
since the previous frame in eye-corner distances (1 for a fresh box), halved after a
failed check.

The fit runs in faced's compiled evaluation of the same model (:mod:`.ert`: a C
library built once by the system's compiler, else numba; identical landmarks, ~4x
faster here, loaded from a cache in ~0.05 s instead of dlib's ~1.1-1.6 s) when either
can be had (``fit = "auto"``), else in dlib's code.
The model loads once per process (:func:`load_models`; :func:`preload` starts it on a
thread); dlib's HOG detector is cached on disk (:func:`frontal_face_detector`: ~2 ms
instead of ~0.5 s).  The model is ``shape_predictor_68_face_landmarks.dat`` from
face-recognition-models (found with importlib, never imported: it imports
pkg_resources), or ``model``; trained on iBUG 300-W, non-commercial (docs/capture.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from faced.devices.trackers.base import Tracker, TrackerError, eye_distance, nonrigid_change
from faced.devices.trackers.dlib_doubt import Box, fit_doubt
from faced.devices.trackers.dlib_models import (MODEL_FILE, compiled_fit, detector_cache_path, find_model,
                                                frontal_face_detector, load_models, preload)
from faced.devices.trackers.mirror_fit import MirrorSchedule, mirrored_fit, net_spread, staged_check
from faced.core.landmarks import Landmarks
from faced.schema import opt

__all__ = ["MODEL_FILE", "DlibOptions", "DlibTracker", "compiled_fit", "detector_cache_path", "find_model", "fit_doubt",
           "frontal_face_detector", "grid_px", "load_models", "preload"]


@dataclass(frozen=True)
class DlibOptions:
    """Options of the dlib tracker."""

    model: str = opt("", "shape predictor .dat path; empty: the one in face-recognition-models")
    fit: Literal["auto", "compiled", "dlib"] = opt(
        "auto", "68-point fit: compiled (faced's own evaluation of the model, a C library or numba: "
                "same landmarks, faster), dlib (dlib's own), auto (compiled when a C compiler or numba is there)")
    detect_widths: tuple[int, ...] = opt((320, 640), "frame widths (px) detection runs at; "
                                         "consecutive misses cycle through them", min=64, max=4096)
    stills: bool = opt(False, "every frame is a still of its own (photos): a frame without a followed face "
                              "tries every detect_widths until one finds a face (faced process sets it for "
                              "images and image folders)")
    fit_min_width: int = opt(320, "frames narrower than this are upscaled to it before fitting", min=0, max=4096)
    verify_every: int = opt(0, "also re-check the face every N frames (0: only when the fit is doubtful)",
                            min=0, max=10000)
    max_misses: int = opt(2, "failed checks in a row before the face counts as lost", min=1, max=100)
    upsample: int = opt(0, "extra dlib pyramid upsampling at detection (slow; 0 or 1)", min=0, max=2)
    detect_threshold: float = opt(0.0, "detector score threshold (higher: fewer false faces)", min=-2.0, max=3.0)
    cut_correlation: float = opt(0.5, "box thumbnails correlating less than this between frames "
                                      "(a cut, the face left) make the fit doubtful", min=-1.0, max=1.0)
    drift_correlation: float = opt(0.3, "a box thumbnail correlating less than this with the one of the "
                                        "last confirmed fit makes the fit doubtful", min=-1.0, max=1.0)
    jump_scale: float = opt(0.07, "frame-to-frame non-rigid change (eye-distance units) that makes "
                                 "the fit doubtful", min=0.001, max=10.0)
    shift_scale: float = opt(0.25, "shift of the fitted face from the box it was fitted in (box "
                                   "sizes) that makes the fit doubtful", min=0.01, max=10.0)
    min_contrast: float = opt(4.0, "a box flatter than this grey-level deviation has no face", min=0.0, max=128.0)
    flat_frames: int = opt(5, "frames in a row the face's box may be flat (black frames) before the face is lost; "
                              "meanwhile it is looked for where it was (no detection, the same fit)", min=0, max=100)
    stability_scale: float = opt(0.08, "frame-to-frame non-rigid change (eye-distance units) that "
                                        "costs ~63% confidence", min=0.001, max=10.0)
    mirror_fit: Literal["off", "check", "average"] = opt(
        "check", "also fit the mirrored crop: check (the two fits' per-region disagreement goes to "
                 "extra['fit_spread'], the retargeting holds a mouth the model cannot explain; the "
                 "landmarks stay the single fit's), average (the landmarks are the two fits' mean), off")
    mirror_every: int = opt(12, "the mirrored fit runs on one tracked frame in this many (its cue is a "
                                "median over several samples; each costs a fit) ...", min=1, max=100)
    spread_alert: float = opt(0.013, "... and on every frame once a mouth fit_spread is above this "
                                     "(eye distances) ...", min=0.0, max=1.0)
    alert_samples: int = opt(2, "... until this many samples in a row are not above it", min=1, max=100)
    mirror_stop_stage: int = opt(8, "with the compiled fit the check first fits the mirrored crop's first N "
                                    "stages of the model's cascade (dlib's 68-point model has 15) and compares "
                                    "the single fit after as many ...", min=1, max=100)
    mirror_stop_below: float = opt(0.009, "... and stops there when that mouth fit_spread is below this (a "
                                          "clean face: the whole fits' spread is measured as small then, "
                                          "docs/fidelity.md); else it fits on to the last stage. 0: always "
                                          "whole fits", min=0.0, max=1.0)
    spread_floor_px: float = opt(0.5, "the mean distance (fit-image pixels) between two whole-pixel roundings "
                                      "of the same point; taken out of fit_spread in quadrature",
                                 min=0.0, max=10.0)


def grid_px(frame_width: int, options: DlibOptions) -> float:
    """The step (frame pixels) of the grid the tracker's points lie on: dlib's fit gives
    whole pixels of the image it fits, which is the frame upscaled to ``fit_min_width``
    when narrower (``extra["grid_px"]``: the retargeting's noise floor adds that
    rounding's error, faced.retarget.noise).  With ``mirror_fit = "average"`` the points are
    the mean of two whole-pixel fits, whose rounding errors are independent: the error of a
    grid sqrt 2 finer."""
    w = options.fit_min_width
    step = frame_width / w if w and frame_width < w else 1.0
    return step / math.sqrt(2.0) if options.mirror_fit == "average" else step


class DlibTracker(Tracker):
    """dlib HOG detection + 68-point shape predictor, with box tracking (module doc)."""

    name = "dlib"
    Options = DlibOptions
    accepts_grey = True

    def __init__(self, options: DlibOptions | None = None) -> None:
        super().__init__(options)
        try:
            import cv2
            import dlib
        except ImportError as err:
            raise TrackerError(
                f"dlib tracker: {err.name} is not installed (pip install -r "
                "requirements/capture.txt -r requirements/retarget.txt)") from err
        self._cv2, self._dlib = cv2, dlib
        model = find_model(self.options.model)
        self._predictor, self._detector, self._detector_lock = load_models(model, self.options.fit)
        self._compiled = not isinstance(self._predictor, dlib.shape_predictor)
        self._staged = self._compiled and getattr(self._predictor, "fit_staged", None) is not None
        self.model_path = model
        self._reset()

    @classmethod
    def prepare_background_load(cls, options: DlibOptions | None = None) -> bool:
        """True with the compiled fit's C library (built, or a compiler to build it): the
        model then comes from its mapped cache (or the parser, in C) and the build holds
        the GIL for milliseconds, once OpenCV and dlib are imported (done here).  dlib's
        deserialiser holds it ~1-1.6 s and numba's start-up ~0.5 s: False."""
        from faced.devices.trackers import ert_c
        o = options if options is not None else DlibOptions()
        if o.fit == "dlib" or (not ert_c.library_path().is_file() and ert_c.compiler() is None):
            return False
        try:
            import cv2  # noqa: F401
            import dlib  # noqa: F401
        except ImportError:
            return False
        return True

    # ---- state -----------------------------------------------------------------------------
    def _reset(self) -> None:
        self._prev: np.ndarray | None = None     # previous landmarks (frame pixels)
        self._prev_box: Box | None = None         # _box_from(self._prev), when already computed
        self._flat = 0                            # flat (black) frames in a row over the face's box
        self._box_rel = (0.0, 0.1, 1.05, 1.05)   # detector box vs landmark bbox (dx, dy, sw, sh)
        self._score = 0.0
        self._since_verify = 0
        self._misses = 0
        self._lost_run = 0
        self._faces = 0
        self._coarse = False
        self._thumb: np.ndarray | None = None      # previous frame's box thumbnail
        self._confirmed: np.ndarray | None = None  # the thumbnail when the detector last saw the face
        self.last_doubt = 0.0
        self._spread: tuple[float, ...] | None = None  # the last fit's per-region mirrored disagreement
        self._schedule = MirrorSchedule(self.options.mirror_every, self.options.spread_alert,
                                        self.options.alert_samples)
        self._check_due = False

    # ---- per frame -------------------------------------------------------------------------
    def _track(self, frame_bgr: np.ndarray | None, t: float) -> Landmarks | None:
        if frame_bgr is None:
            raise TrackerError("dlib tracker needs a frame")
        self._spread = None               # this frame's mirrored-fit cue, when _fit runs it
        self._check_due = self._schedule.step()
        cv2 = self._cv2
        o = self.options
        h, w = frame_bgr.shape[:2]
        gray = frame_bgr if frame_bgr.ndim == 2 else cv2.cvtColor(frame_bgr, cv2.COLOR_BGR2GRAY)
        fit_scale = 1.0
        if o.fit_min_width and w < o.fit_min_width:
            fit_scale = o.fit_min_width / w
            fit_img = cv2.resize(gray, (round(w * fit_scale), round(h * fit_scale)),
                                 interpolation=cv2.INTER_LINEAR)
        else:
            fit_img = gray
        detected = fresh = False
        jump = 0.0
        if self._prev is None:
            found = self._detect(gray)
            for _ in range(len(o.detect_widths) - 1 if o.stills else 0):
                if found is not None:
                    break
                found = self._detect(gray)        # a miss moved to the next width
            if found is None:
                return None
            detected = fresh = True
            if self._coarse:           # found small at the detection scale: refine locally
                found = self._verify(gray, found) or found
            points = self._fit(fit_img, found, fit_scale)
            box = found
        else:
            box = self._prev_box or self._box_from(self._prev)
            self._since_verify += 1
            points = self._fit(fit_img, box, fit_scale)
            fitted = self._box_from(points)
            self._prev_box = fitted            # next frame's box, unless re-boxed below
            look = self._appearance(gray, fitted)
            if look is None:                 # a flat image where the face was (a black frame): none
                self._flat += 1              # this frame; looked for where it was, flat_frames times
                self._prev_box = box
                if self._flat > o.flat_frames:
                    self._prev, self._flat = None, 0
                return None
            back, self._flat = self._flat > 0, 0     # back after flat frames: a failed check drops it
            jump = nonrigid_change(self._prev, points)
            doubt = fit_doubt(jump, box, fitted, look, self._thumb, self._confirmed, o)
            self.last_doubt = doubt
            self._thumb = look
            timer = bool(o.verify_every) and self._since_verify >= o.verify_every
            if doubt >= 1.0 or timer:
                self._since_verify = 0
                found = self._verify(gray, fitted)
                if found is None:
                    found = self._detect(gray)   # moved away from the box: look everywhere
                    detected = found is not None
                if found is None:
                    self._misses += 1
                    if self._misses >= o.max_misses or back:
                        self._prev = None
                        return None
                else:
                    self._misses = 0
                    box, fresh = found, True
                    points = self._fit(fit_img, box, fit_scale)
        if not self._plausible(points, w, h):
            self._prev = None
            return None
        stability = 1.0
        if not fresh:        # tracked: jump was measured on these very points
            stability = float(np.exp(-(jump / o.stability_scale) ** 2))
        if fresh:
            self._learn_box(box, points)
            self._prev_box = self._box_from(points)
            self._thumb = self._confirmed = self._appearance(gray, self._prev_box)
        self._prev = points
        conf = (1.0 / (1.0 + np.exp(-3.0 * (self._score + 0.6)))) * stability
        if self._misses:
            conf *= 0.5
        extra = {"tracker": self.name, "faces": self._faces, "detected": detected, "grid_px": grid_px(w, o)}
        if self._spread is not None:     # the frame's check (the last fit's, after a re-detection)
            self._schedule.saw(self._spread[3])
            extra["fit_spread"] = self._spread
        return Landmarks(points=points, confidence=float(np.clip(conf, 0.0, 1.0)),
                         frame_size=(w, h), t=t, extra=extra)

    # ---- pieces ----------------------------------------------------------------------------
    def _detect(self, gray: np.ndarray) -> tuple[float, float, float, float] | None:
        """Full-frame detection at one of ``detect_widths``; the largest face's box in
        frame pixels (l, t, r, b), or None."""
        cv2 = self._cv2
        h, w = gray.shape
        widths = self.options.detect_widths
        target = widths[self._lost_run % len(widths)]
        scale = target / w
        img = gray if abs(scale - 1.0) < 1e-3 else cv2.resize(
            gray, (max(1, round(w * scale)), max(1, round(h * scale))),
            interpolation=cv2.INTER_AREA if scale < 1 else cv2.INTER_LINEAR)
        self.stats.detections += 1
        with self._detector_lock:
            rects, scores, _ = self._detector.run(img, self.options.upsample, self.options.detect_threshold)
        if not rects:
            self._lost_run += 1
            self._faces = 0
            return None
        self._lost_run = 0
        self._faces = len(rects)
        if len(rects) > 1:
            self.stats.several_faces += 1
        best = max(range(len(rects)), key=lambda i: rects[i].width() * rects[i].height())
        r = rects[best]
        self._score = float(scores[best])
        self._since_verify = 0
        self._misses = 0
        self._coarse = r.width() < 90
        return (r.left() / scale, r.top() / scale, (r.right() + 1) / scale, (r.bottom() + 1) / scale)

    def _verify(self, gray: np.ndarray, box: tuple[float, float, float, float]
                ) -> tuple[float, float, float, float] | None:
        """Detection in a crop around ``box`` scaled so the face is ~100 px: the box of
        the face found there (frame pixels), or None."""
        cv2 = self._cv2
        h, w = gray.shape
        l, t, r, b = box
        bw, bh = r - l, b - t
        x0, y0 = int(max(0, l - 0.5 * bw)), int(max(0, t - 0.5 * bh))
        x1, y1 = int(min(w, r + 0.5 * bw)), int(min(h, b + 0.5 * bh))
        if x1 - x0 < 16 or y1 - y0 < 16:
            return None
        crop = gray[y0:y1, x0:x1]
        scale = 100.0 / max(bw, 1.0)
        crop = cv2.resize(crop, (max(1, round((x1 - x0) * scale)), max(1, round((y1 - y0) * scale))),
                          interpolation=cv2.INTER_AREA if scale < 1 else cv2.INTER_LINEAR)
        self.stats.detections += 1
        with self._detector_lock:
            rects, scores, _ = self._detector.run(crop, 0, self.options.detect_threshold - 0.3)
        if not rects:
            return None
        best = max(range(len(rects)), key=lambda i: rects[i].width() * rects[i].height())
        rr = rects[best]
        self._score = float(scores[best])
        return (x0 + rr.left() / scale, y0 + rr.top() / scale,
                x0 + (rr.right() + 1) / scale, y0 + (rr.bottom() + 1) / scale)

    def _fit(self, img: np.ndarray, box: tuple[float, float, float, float], scale: float) -> np.ndarray:
        l, t, r, b = (int(round(v * scale)) for v in box)
        rect = (l, t, r - 1, b - 1)
        mode = self.options.mirror_fit
        if mode == "average" or (mode == "check" and self._check_due):
            pts, spread, other = self._fit_both(img, rect, mode == "average")
            self.stats.mirror_fits += 1
            self._spread = spread
            if mode == "average":
                pts = (pts + other) * 0.5
        else:
            pts = self._fit_rect(img, rect)
        if scale != 1.0:
            pts = (pts + 0.5) / scale - 0.5
        return pts

    def _fit_both(self, img: np.ndarray, rect: tuple[int, int, int, int], whole: bool
                  ) -> tuple[np.ndarray, tuple[float, ...], np.ndarray]:
        """(the single fit, the per-region spread, the mirrored fit mapped back), pixels of
        ``img``: :func:`.mirror_fit.staged_check` with the C kernel (the early stop never
        when ``whole``), else two whole fits on OpenCV's flipped copy."""
        o = self.options
        if not self._staged:
            pts = self._fit_rect(img, rect)
            other = mirrored_fit(self._fit_rect, img, rect, self._cv2.flip(img, 1))
            return pts, net_spread(pts, other, o.spread_floor_px), other
        stop = 0 if whole or o.mirror_stop_below <= 0 else o.mirror_stop_stage
        pts, spread, other, stopped = staged_check(self._predictor.fit_staged, self._predictor.n_stages, img,
                                                   rect, stop, o.mirror_stop_below, o.spread_floor_px)
        self.stats.mirror_stops += stopped
        return pts, spread, other

    def _fit_rect(self, img: np.ndarray, rect: tuple[int, int, int, int]) -> np.ndarray:
        """The 68 points (fit-image pixels) of the model in dlib's inclusive ``rect``."""
        if self._compiled:
            return self._predictor.fit(img, rect)
        shape = self._predictor(img, self._dlib.rectangle(*rect))
        return np.array([(p.x, p.y) for p in shape.parts()], dtype=np.float64)

    def _learn_box(self, box: tuple[float, float, float, float], points: np.ndarray) -> None:
        lo, hi = points.min(0), points.max(0)
        size = np.maximum(hi - lo, 1.0)
        centre = (lo + hi) / 2
        l, t, r, b = box
        self._box_rel = (((l + r) / 2 - centre[0]) / size[0], ((t + b) / 2 - centre[1]) / size[1],
                         (r - l) / size[0], (b - t) / size[1])

    def _box_from(self, points: np.ndarray) -> tuple[float, float, float, float]:
        (x0, y0), (x1, y1) = points.min(0).tolist(), points.max(0).tolist()
        w, h = max(x1 - x0, 1.0), max(y1 - y0, 1.0)
        dx, dy, sw, sh = self._box_rel
        cx, cy = (x0 + x1) / 2 + dx * w, (y0 + y1) / 2 + dy * h
        bw, bh = sw * w, sh * h
        return (cx - bw / 2, cy - bh / 2, cx + bw / 2, cy + bh / 2)

    def _appearance(self, gray: np.ndarray, box: tuple[float, float, float, float]) -> np.ndarray | None:
        """A 16x16 zero-mean unit-norm thumbnail of the box (None when the box is flat
        or outside the frame): consecutive thumbnails of a followed face correlate
        highly; a scene cut or a face that left does not."""
        h, w = gray.shape
        l, t, r, b = box
        x0, y0, x1, y1 = int(max(0, l)), int(max(0, t)), int(min(w, r)), int(min(h, b))
        if x1 - x0 < 8 or y1 - y0 < 8:
            return None
        cv2 = self._cv2
        thumb = cv2.resize(gray[y0:y1, x0:x1], (16, 16), interpolation=cv2.INTER_AREA)
        mean, dev = cv2.meanStdDev(thumb)          # dev * 16: the norm of the 256 deviations
        sd = float(dev[0, 0])
        if sd < self.options.min_contrast or sd <= 0.0:
            return None
        v = thumb.reshape(-1).astype(np.float32)
        v -= float(mean[0, 0])
        v *= 1.0 / (16.0 * sd)
        return v

    @staticmethod
    def _plausible(points: np.ndarray, w: int, h: int) -> bool:
        """The fit is a face inside the frame: finite, eyes apart, centre in the frame."""
        if not np.isfinite(points).all():
            return False
        iod = eye_distance(points)
        if iod < 4.0:
            return False
        cx, cy = points.mean(0)
        return -0.1 * w <= cx <= 1.1 * w and -0.1 * h <= cy <= 1.1 * h

    def info(self) -> dict[str, Any]:
        return {"tracker": self.name, "model": str(self.model_path),
                "fit": "compiled" if self._compiled else "dlib"}
