"""Frozen option dataclasses for the retargeting pipeline (one per stage).

Each stage's options are its constructor's arguments; :class:`RetargetOptions` groups
them and is what ``[sources.webcam]`` (and ``faced process``) pass to
:class:`faced.retarget.pipeline.Retargeter`.  Pure module.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Literal

from faced.schema import opt

__all__ = ["NeutralOptions", "RegionFilter", "BrowsFilter", "EyesFilter", "MouthFilter", "HeadFilter",
           "GazeFilter", "MediaPipeFilters", "FilterOptions", "PoseOptions", "GazeOptions", "YAW_RANGE",
           "PITCH_RANGE", "PUPIL_YAW_GAIN", "PUPIL_PITCH_GAIN", "LOOK_MAX", "RobustOptions", "RetargetOptions",
           "legacy_options"]


@dataclass(frozen=True)
class NeutralOptions:
    """How the neutral (rest) face is obtained."""

    mode: Literal["adaptive", "first", "auto"] = opt(
        "adaptive", "adaptive: no neutral start needed (a population prior in the person's proportions, "
                    "then robust per-AU quantiles over a long window; `calibrate` or a saved neutral win); "
                    "first: mean of the first `frames` face frames (the paper's); "
                    "auto: running median of the shape over `auto_window_s`",
        choices=("adaptive", "first", "auto"))
    frames: int = opt(20, "face frames averaged for a neutral capture", min=1, max=1000)
    auto_window_s: float = opt(8.0, "auto mode: running-median window (seconds)", min=0.5, max=600.0)
    auto_every: int = opt(5, "auto mode: keep one frame in this many for the median", min=1, max=100)
    path: str = opt("", "neutral file; empty: $XDG_STATE_HOME/faced/neutral-<user>.npz")
    user: str = opt("", "user name for the per-user neutral file; empty: the login name")
    load_at_start: bool = opt(True, "load the saved neutral when the pipeline starts")
    save_on_capture: bool = opt(True, "save the neutral when a capture completes")
    adaptive_window: int = opt(600, "adaptive: samples in the rest window (every frame for the first "
                                    "quarter, then one in 3 frames: ~50 s at 30 fps)", min=30, max=100000)
    adaptive_tolerance: float = opt(1.0, "adaptive: scales how far (x each AU's rest_tol x D_max; the "
                                          "brows' 0.4 x ES) a rest value may move from the population prior",
                                    min=0.0, max=100.0)


@dataclass(frozen=True)
class RegionFilter:
    """One Euro filter parameters (Casiez et al. 2012) for one group of channels."""

    min_cutoff: float = opt(1.5, "cutoff (Hz) at rest: lower is smoother", min=0.01, max=100.0)
    beta: float = opt(0.5, "speed coefficient: higher follows fast moves with less lag", min=0.0, max=1000.0)
    d_cutoff: float = opt(1.0, "cutoff (Hz) for the speed estimate", min=0.01, max=100.0)

def _region_filter(name: str, min_cutoff: float, beta: float) -> type:
    """A RegionFilter subclass whose defaults are this region's (so a partial table in
    a config keeps the region's other defaults)."""
    ns = {
        "__annotations__": {"min_cutoff": "float", "beta": "float"},
        "__module__": __name__,
        "__doc__": f"One Euro parameters for {name}.",
        "min_cutoff": opt(min_cutoff, "cutoff (Hz) at rest: lower is smoother", min=0.01, max=100.0),
        "beta": opt(beta, "speed coefficient: higher follows fast moves with less lag", min=0.0, max=1000.0),
    }
    return dataclass(frozen=True)(type(name, (RegionFilter,), ns))


if TYPE_CHECKING:  # for the type checker, each region's filter is a RegionFilter
    BrowsFilter = RegionFilter
    EyesFilter = RegionFilter
    MouthFilter = RegionFilter
    MpBrowsFilter = RegionFilter
    MpEyesFilter = RegionFilter
    MpMouthFilter = RegionFilter
    HeadFilter = RegionFilter
    GazeFilter = RegionFilter
else:  # at run time each has its own defaults, which the config schema reads
    BrowsFilter = _region_filter("BrowsFilter", 5.0, 0.3)
    EyesFilter = _region_filter("EyesFilter", 3.0, 1.0)
    MouthFilter = _region_filter("MouthFilter", 2.0, 0.8)
    HeadFilter = _region_filter("HeadFilter", 1.0, 0.05)
    GazeFilter = _region_filter("GazeFilter", 2.0, 0.05)
    # MediaPipe's points: today's values (bench.fidelity --tune-filters --mediapipe's pick for
    # the mouth, 0.5 Hz / 5 / d_cutoff 3 Hz, measured and not kept: docs/fidelity.md round 36)
    MpBrowsFilter = _region_filter("MpBrowsFilter", 5.0, 0.3)
    MpEyesFilter = _region_filter("MpEyesFilter", 3.0, 1.0)
    MpMouthFilter = _region_filter("MpMouthFilter", 2.0, 0.8)

#: the regions whose settings depend on the tracker (FilterOptions.for_tracker)
_TRACKED = ("brows", "eyes", "mouth")


@dataclass(frozen=True)
class MediaPipeFilters:
    """One Euro settings for MediaPipe's points (far less noisy than dlib's)."""

    brows: MpBrowsFilter = opt(MpBrowsFilter(), "AU2/AU4/AU1 (brows) with MediaPipe's points")
    eyes: MpEyesFilter = opt(MpEyesFilter(), "AU5/AU43 (eyelids) with MediaPipe's points")
    mouth: MpMouthFilter = opt(MpMouthFilter(), "mouth and jaw AUs with MediaPipe's points")


@dataclass(frozen=True)
class FilterOptions:
    """Smoothing of AUs, weights, head pose and gaze, and the face presence fade."""

    enabled: bool = opt(True, "apply One Euro filters")
    brows: BrowsFilter = opt(BrowsFilter(), "AU2/AU4/AU1 (brows)")
    eyes: EyesFilter = opt(EyesFilter(), "AU5/AU43 (eyelids: blinks are fast)")
    mouth: MouthFilter = opt(MouthFilter(), "mouth and jaw AUs")
    head: HeadFilter = opt(HeadFilter(), "head yaw/pitch/roll (degrees)")
    gaze: GazeFilter = opt(GazeFilter(), "gaze angles (degrees)")
    min_confidence: float = opt(0.3, "tracker confidence below this counts as no face", min=0.0, max=1.0)
    full_confidence: float = opt(0.6, "tracker confidence at which the source is at full strength", min=0.0, max=1.0)
    fade_in_ms: float = opt(150.0, "presence fade-in when a face appears", min=0.0, max=10000.0)
    fade_out_ms: float = opt(300.0, "presence fade-out when the face is lost", min=0.0, max=10000.0)
    per_tracker: bool = opt(True, "frames from MediaPipe (tracker = \"mediapipe\"): brows, eyes and mouth "
                                  "use the `mediapipe` settings (by default today's values above: "
                                  "docs/fidelity.md round 36), except a region whose table above is set "
                                  "to other than its default (an explicit table wins); false: the tables "
                                  "above for every tracker")
    mediapipe: MediaPipeFilters = opt(MediaPipeFilters(), "One Euro for MediaPipe's points (see per_tracker)")

    def for_tracker(self, tracker: str) -> FilterOptions:
        """These options as used on ``tracker``'s points (Landmarks.extra["tracker"]): with
        ``per_tracker`` and MediaPipe, each region left at its default takes ``mediapipe``'s."""
        if not self.per_tracker or tracker != "mediapipe":
            return self
        own = {r: getattr(self.mediapipe, r) for r in _TRACKED if getattr(self, r) == _DEFAULT_REGIONS[r]}
        return replace(self, **own) if own else self


_DEFAULT_REGIONS = {r: getattr(FilterOptions(), r) for r in _TRACKED}


@dataclass(frozen=True)
class PoseOptions:
    """Head pose estimation and its per-character offsets and limits."""

    enabled: bool = opt(True, "publish the head pose solved with cv2.solvePnP (rotation compensation "
                                  "solves it in any case; off: the tracker's pose or none)")
    prefer_tracker: bool = opt(False, "use the tracker's own pose when it gives one (SolvePnP still "
                                      "runs for rotation compensation)")
    focal: float = opt(0.0, "camera focal length in pixels; 0: the frame width", min=0.0, max=1e5)
    offset: tuple[float, float, float] = opt((0.0, 0.0, 0.0), "yaw, pitch, roll added (degrees, per character)")
    limits: tuple[float, float, float] = opt((60.0, 40.0, 45.0), "|yaw|, |pitch|, |roll| clamp (degrees)")
    scale: tuple[float, float, float] = opt((1.0, 1.0, 1.0), "yaw, pitch, roll gains (negative mirrors)")
    relative_to_neutral: bool = opt(False, "report angles relative to the neutral capture's pose")
    personalise: bool = opt(True, "after calibration, solve pose against the person's own frontal shape "
                                  "(generic depth) instead of the generic face")
    learn_depth: bool = opt(True, "refine the personalised face's depths from turned views (pose and "
                                  "frontalisation then fit this head, not the generic one)")


#: The gaze's gain (docs/fidelity.md round 35): the iris sits 0.78 half eye widths from the eyeball's centre
#: (MediaPipe's canonical mesh, a 12 mm eyeball fitted to its lids, the iris plane 10.4 mm from the centre),
#: so a known rotation of the eye in the head, projected, reads 76 degrees per half width of the offset
#: (0.93-0.99 of the rotation, 12-31 deg; tests/retarget/test_gaze_head.py); MediaPipe's irises against its
#: eyeLook* say the same (eyeLook 1 at 0.43 half widths: ~32 deg).  LOOK_MAX: eyeLook* weight 1 at 44 deg,
#: not 32: wolfgang reversed's rest sits 0.2 half widths off her straight look, and 32-40 read her eyeLook*
#: false positives over 4 % (5.1 % at 40).  Pupils found in the frame: PUPIL_*_GAIN times the irises' gain,
#: the most their false positives allow (every run <= 5 %: 0.8 read carphone's 6.7 %; the pitch, pulled up by
#: the lashes' shadow, wolfgang's eyeLookUp), so their angles are ~0.7 / 0.46 of the eye's rotation.
YAW_RANGE = 76.0
PITCH_RANGE = 76.0
PUPIL_YAW_GAIN = 0.7
PUPIL_PITCH_GAIN = 0.46
LOOK_MAX = 44.0


@dataclass(frozen=True)
class GazeOptions:
    """Eye direction: from tracker irises, else from pupils found in the frame."""

    enabled: bool = opt(True, "estimate gaze and publish eyeLook* and eye angles")
    method: Literal["auto", "iris", "pupil"] = opt(
        "auto", "auto: irises when the tracker gives them, else pupils from the frame",
        choices=("auto", "iris", "pupil"))
    yaw_range: float = opt(YAW_RANGE, "eye yaw (degrees) per half eye width the iris moves from its rest "
                           "(the eye's rotation: a 12 mm eyeball; docs/fidelity.md round 35)", min=1.0, max=150.0)
    pitch_range: float = opt(PITCH_RANGE, "eye pitch (degrees) per half eye width the iris moves from its rest",
                             min=1.0, max=150.0)
    pupil_yaw_gain: float = opt(PUPIL_YAW_GAIN, "pupils found in the frame: yaw_range times this (their jitter's "
                                                "false looks; docs/fidelity.md round 35)", min=0.0, max=2.0)
    pupil_pitch_gain: float = opt(PUPIL_PITCH_GAIN, "pupils found in the frame: pitch_range times this (the lashes' "
                                                    "shadow pulls them up)", min=0.0, max=2.0)
    look_max: float = opt(LOOK_MAX, "eye angle (degrees) mapped to eyeLook* weight 1", min=1.0, max=90.0)
    blink_hold: float = opt(0.6, "AU43 above this: the pupil is hidden (the other eye's look is used; both "
                            "hidden: the last look for 0.4 s, then the yaw at rest, the pitch kept)", min=0.0, max=1.0)
    noise_floor: float = opt(2.0, "pupils found in the frame: dead zone per offset in standard deviations "
                                  "of its measured jitter (0: off; docs/fidelity.md round 22)", min=0.0, max=20.0)
    iris_noise_floor: float = opt(0.0, "the same for the tracker's irises (MediaPipe's)", min=0.0, max=20.0)


@dataclass(frozen=True)
class RobustOptions:
    """Noise floors and implausible shapes (docs/retarget.md)."""

    noise_floor: float = opt(4.0, "dead zone per AU in standard deviations of its measured jitter "
                                  "(0: off)", min=0.0, max=20.0)
    noise_prior_px: float = opt(0.5, "landmark jitter (pixels) assumed until it is measured", min=0.0, max=20.0)
    plausibility: bool = opt(True, "a region whose shape is implausible (occluded, crossed lids or lips) "
                                   "holds its last good values and fades to rest")
    hold_ms: float = opt(600.0, "implausible region: fade from the last good values to rest over this",
                         min=0.0, max=10000.0)
    limit: float = opt(1.2, "a signed AU displacement beyond this many FAPUs is implausible (2.5 times "
                            "that for the lip gap and the jaw drop)", min=0.1, max=100.0)
    fit_spread_limit: float = opt(0.016, "the mouth is implausible while the tracker's mirrored fits disagree "
                                         "about it by more than this (eye distances, median of "
                                         "fit_spread_frames samples; dlib's extra['fit_spread']; 0: off)",
                                  min=0.0, max=1.0)
    fit_spread_frames: int = opt(16, "fit spread samples (the tracker's, one every dlib.mirror_every frames) "
                                     "whose median, each weighted by the frames it stands for, is compared "
                                     "with fit_spread_limit",
                                 min=1, max=100)
    fit_spread_release: float = opt(0.7, "a mouth held by its fit spread is released when the median falls "
                                         "below this fraction of fit_spread_limit", min=0.1, max=1.0)
    freeze_ms: float = opt(2000.0, "the same points frame after frame (a camera or virtual camera that "
                                   "repeats its last picture) for longer than this: the face is stale and "
                                   "fades to rest as a lost face does (after the warm-up, repeated frames "
                                   "never teach the adaptive rest, the depths or the noise floor; 0: never "
                                   "stale)",
                           min=0.0, max=600000.0)


@dataclass(frozen=True)
class RetargetOptions:
    """The whole landmarks -> weights pipeline."""

    neutral: NeutralOptions = opt(NeutralOptions(), "neutral face calibration")
    filters: FilterOptions = opt(FilterOptions(), "smoothing and presence fade")
    pose: PoseOptions = opt(PoseOptions(), "head pose")
    gaze: GazeOptions = opt(GazeOptions(), "gaze")
    mapping: str = opt("default", "AU -> ARKit mapping: a name in faced/data/mappings/ "
                                  "(or ~/.config/faced/mappings/) or a TOML path")
    mapping_table: dict[str, dict[str, float]] = opt(
        {}, "inline AU -> ARKit table {ARKit name = {AU key = coefficient}}; replaces `mapping` when set")
    compensate_rotation: bool = opt(True, "undo head rotation before measuring AUs (beyond the paper)")
    mirrored: bool = opt(False, "frames are mirrored (selfie view): swap the subject's sides")
    d_max: dict[str, float] = opt({}, "override D_max per AU key (AU27 = 1.0 ...)")
    robust: RobustOptions = opt(RobustOptions(), "noise floors and implausible shapes")
    method: Literal["aus", "learned", "hybrid"] = opt(
        "aus", "aus: weights from action units; learned: the tracker's own blendshapes (MediaPipe) "
               "through the same filters; hybrid: learned for `learned_channels`, AUs for the rest",
        choices=("aus", "learned", "hybrid"))
    learned_channels: tuple[str, ...] = opt(
        ("cheekPuff", "jawForward", "mouthShrugUpper", "mouthRollLower", "mouthRollUpper", "mouthPressLeft",
         "mouthPressRight", "mouthDimpleLeft", "mouthDimpleRight", "noseSneerLeft", "noseSneerRight",
         "cheekSquintLeft", "cheekSquintRight", "eyeSquintLeft", "eyeSquintRight"),
        "hybrid: channels taken from the tracker's learned blendshapes")


def legacy_options() -> RetargetOptions:
    """The pipeline as it was before issue 9 (benchmarks compare against it): the paper's
    neutral from the first 20 face frames, no noise floors, no plausibility checks, the
    hand-set brows filter."""
    from faced.retarget.mapping import DEFAULT_TABLE, LEGACY_CHANNELS, LEGACY_ROWS

    return RetargetOptions(neutral=NeutralOptions(mode="first", load_at_start=False, save_on_capture=False),
                           robust=RobustOptions(noise_floor=0.0, plausibility=False),
                           filters=FilterOptions(brows=BrowsFilter(min_cutoff=1.0, beta=0.3)),
                           mapping_table={k: dict(LEGACY_ROWS.get(k, DEFAULT_TABLE[k])) for k in LEGACY_CHANNELS})
