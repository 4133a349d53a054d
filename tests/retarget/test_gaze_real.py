"""The gaze on real faces (docs/fidelity.md rounds 22, 24, 30): the adaptive neutral's gaze
(GazeRest: where the eyes look most of the time, not the first frames' look, near a prior), the
pupils' noise floor (GazeJitter: a dead zone of k measured jitter sds), one look for both eyes
and no look held through a closure (GazeEstimator.angles)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from faced.retarget.gaze import (GAZE_HOLD_S, GAZE_PRIOR, GAZE_RAMP, GAZE_START_V, GAZE_TOLERANCE, GazeEstimator,
                                 GazeJitter, GazeRest)
from faced.retarget.options import GazeOptions, NeutralOptions, RetargetOptions
from faced.retarget.pipeline import Retargeter

WOLFGANG = "WolfgangLanger_Pexels.mp4"


def test_rest_is_the_median_of_the_window_once_started() -> None:
    rest = GazeRest(window=40, every=3, refresh=5, start=10)
    down, straight = [(0.0, 0.2), (0.1, 0.2)], [(0.0, -0.2), (0.1, -0.2)]
    for _ in range(9):
        rest.add(down)
    assert rest.neutral is None
    rest.add(down)
    assert rest.neutral is not None and np.allclose(rest.neutral, [[0.0, 0.2], [0.1, 0.2]])
    for _ in range(200):                 # the window (40 samples, one frame in 3 once 10 are in) fills
        rest.add(straight)
    assert np.allclose(rest.neutral, [[0.0, -0.2], [0.1, -0.2]])
    rest.reset()
    assert rest.neutral is None


def test_the_prior_holds_the_rest_until_the_window_has_evidence() -> None:
    """Round 24: with a source's prior the rest is the prior before any sample; its v moves
    from the prior by at most GAZE_START_V growing to GAZE_TOLERANCE[1] over GAZE_RAMP
    samples (a start looking down is not rest), its h follows the median until GAZE_RAMP samples are in and
    then stays within GAZE_TOLERANCE[0] (a long look aside is not rest either)."""
    h0, v0 = GAZE_PRIOR["iris"]
    th, tv = GAZE_TOLERANCE
    rest = GazeRest(source="iris")
    assert rest.neutral is not None and np.allclose(rest.neutral, [[h0, v0], [h0, v0]])
    down = [(0.5, v0 + 0.4), (-0.5, v0 + 0.4)]      # looking down and aside
    for _ in range(30):
        rest.add(down)
    nl = rest.neutral
    assert nl is not None
    assert np.allclose(nl[:, 1], v0 + GAZE_START_V + (tv - GAZE_START_V) * 30 / GAZE_RAMP), nl    # v: barely moved
    assert np.allclose(nl[:, 0], [0.5, -0.5]), nl                      # h: the median's own
    for _ in range(GAZE_RAMP):
        rest.add(down)
    nl = rest.neutral
    assert nl is not None
    assert np.allclose(nl, [[h0 + th, v0 + tv], [h0 - th, v0 + tv]]), nl
    own = [(0.1, v0 + 0.12), (-0.05, v0 - 0.12)]    # a person's own straight look, within tolerance
    for _ in range(3000):
        rest.add(own)
    assert rest.neutral is not None and np.allclose(rest.neutral, own), rest.neutral
    vp = GAZE_PRIOR["pupil"][1]
    assert v0 + 0.12 > vp + tv and v0 - 0.12 > vp - tv   # the left eye's v is outside the pupils' tolerance
    rest.use_prior("pupil")                          # another source: its own prior, the same window, at once
    assert np.allclose(rest.neutral, [[0.1, vp + tv], [-0.05, v0 - 0.12]]), rest.neutral
    rest.use_prior("iris")
    assert np.allclose(rest.neutral, own), rest.neutral
    rest.use_prior("pupil")
    rest.reset()
    assert np.allclose(rest.neutral, [GAZE_PRIOR["pupil"]] * 2)


def test_jitter_is_the_robust_sd_of_the_frame_changes() -> None:
    rng = np.random.default_rng(5)
    jit = GazeJitter(window=300, min_samples=15, refresh=10)
    sd = np.array([0.02, 0.01, 0.04, 0.03])
    base = np.zeros(4)
    for i in range(400):
        if i % 50 == 49:                 # a saccade: a change far beyond the jitter is motion
            base = base + 0.5
        o = base + rng.normal(0, sd)
        jit.add([(o[0], o[1]), (o[2], o[3])])
        if i % 7 == 0:                   # a frozen frame (the same offsets again) measures nothing
            jit.add([(o[0], o[1]), (o[2], o[3])])
    assert jit.sigma is not None
    both = np.hypot(sd[[0, 1]], sd[[2, 3]]) / 2       # the two eyes' means [h, v]: independent noise here
    assert np.allclose(jit.sigma, np.concatenate([sd, both]), rtol=0.15), jit.sigma
    dz = jit.dead_zone(2.0)
    assert dz is not None and np.allclose(dz, 2.0 * np.array(jit.sigma))
    fresh = GazeJitter(min_samples=15)
    fresh.add([(0.0, 0.0), (0.0, 0.0)])
    fresh.reset_pairs()
    assert fresh.dead_zone(2.0) is None



def test_one_look_for_both_eyes_and_no_look_held_through_a_closure() -> None:
    """Round 30 (GazeEstimator.angles): both eyes open, each reads the mean of the two eyes'
    distances from the rest, less the mean's own dead zone (GazeJitter's last two); one eye
    hidden by its lid, both read the open eye's; both hidden, the last look is kept (NaN) for
    GAZE_HOLD_S of media time, then the yaw is the rest's (0) and the pitch still kept."""
    est = GazeEstimator(GazeOptions(yaw_range=30.0, pitch_range=20.0))
    rest = np.array([[0.0, -0.2], [0.1, -0.2]])
    offsets = [(0.3, -0.1), (0.1, -0.3)]             # left: 0.3 aside, 0.1 down; right: 0, 0.1 up
    zone = [0.05, 0.05, 0.05, 0.05, 0.02, 0.01]
    assert est.angles(offsets, rest, zone) == pytest.approx([(0.15 - 0.02) * 30, 0.0, (0.15 - 0.02) * 30, 0.0])
    assert est.angles(offsets, rest, None, (False, True)) == pytest.approx([0.3 * 30, -0.1 * 20] * 2)
    assert est.angles(offsets, rest, None, (True, False)) == pytest.approx([0.0, 0.1 * 20] * 2)
    for t in (1.0, 1.0 + GAZE_HOLD_S / 2, 1.0 + GAZE_HOLD_S * 0.99):
        assert all(math.isnan(a) for a in est.angles(offsets, rest, zone, (True, True), t))
    late = est.angles(offsets, rest, zone, (True, True), 1.0 + GAZE_HOLD_S * 1.01)
    assert late[0] == late[2] == 0.0 and math.isnan(late[1]) and math.isnan(late[3])
    est.angles(offsets, rest, zone, (False, False), 2.0)             # open again: a new closure
    assert all(math.isnan(a) for a in est.angles(offsets, rest, zone, (True, True), 2.1))

@pytest.mark.parametrize("seed", range(1, 9))
def test_a_still_real_face_at_176x144_keeps_its_eyes_still(carphone_frames, seed) -> None:
    """carphone's first frame (176x144, his eyes 9 px wide) with fresh sensor noise (sigma 3
    grey levels) each frame, tracked by dlib, the pupils found in each frame as live: after
    1 s every eyeLook* stays <= 0.1 (issue 9's still face), for any draw of the noise
    (0.16-0.21 on seeds 1-8 before the pupils' dead zone, round 22; 0.009-0.059 after it, and
    0.008-0.031 since round 30's one look for both eyes)."""
    frame = carphone_frames[0]
    assert frame.shape[:2] == (144, 176)
    worst, shown = _still_face_looks(frame, "dlib", seed, 120)      # the pupils come from the frame
    assert shown >= 80
    assert worst <= 0.1, worst


def _still_face_looks(frame: np.ndarray, tracker_name: str, seed: int, n: int) -> tuple[float, int]:
    """``frame`` with fresh sensor noise (sigma 3 grey levels) ``n`` times, tracked by
    ``tracker_name`` as live (dlib: the pupils found in the frame; MediaPipe: its irises): the
    largest eyeLook* from 1 s on, and the frames with a gaze."""
    from faced.devices import trackers
    rng = np.random.default_rng(seed)
    tracker = trackers.create(tracker_name)
    rt = Retargeter(_options())
    worst, shown = 0.0, 0
    try:
        for i in range(n):
            noisy = np.clip(frame + rng.normal(0, 3.0, frame.shape), 0, 255).astype(np.uint8)
            lm = tracker.track(noisy, i / 30)
            assert lm is not None and (lm.iris is None) == (tracker_name == "dlib")
            res = rt.update(lm, i / 30, frame=noisy)
            if i >= 30 and res.gaze is not None:
                shown += 1
                worst = max(worst, max(v for k, v in res.weights.items() if k.startswith("eyeLook")))
    finally:
        tracker.close()
    return worst, shown


@pytest.mark.parametrize("seed", range(1, 4))
def test_a_still_face_tracked_by_mediapipe_reads_no_look_after_a_second(carphone_frames, seed) -> None:
    """The same still frame tracked by MediaPipe (its irises, their parallax corrected at faced's
    solved pitch of his head, +9.2 deg; MediaPipe's own +4.0): the correction put his straight look
    0.06 half widths below the irises' prior, past the rest's starting tolerance (0.05), so he read
    eyeLookDown 0.105-0.114 at 1 s on seeds 1-3, drifting to 0 by 4 s (review 12).  The pitch's
    correction now takes the tracker's own pitch (gaze.parallax): every eyeLook* <= 0.1 from 1 s on
    (issue 9's still face; 0.045-0.053)."""
    worst, shown = _still_face_looks(carphone_frames[0], "mediapipe", seed, 90)     # the tracker's irises
    assert shown >= 55
    assert worst <= 0.1, worst


def _options() -> RetargetOptions:
    return RetargetOptions(neutral=NeutralOptions(load_at_start=False, save_on_capture=False))


def _mp_looks(tracked: list) -> tuple[np.ndarray, np.ndarray]:
    up = np.array([np.nan if lm is None else (lm.blendshapes["eyeLookUpLeft"] + lm.blendshapes["eyeLookUpRight"]) / 2
                   for lm in tracked])
    down = np.array([np.nan if lm is None else
                     (lm.blendshapes["eyeLookDownLeft"] + lm.blendshapes["eyeLookDownRight"]) / 2 for lm in tracked])
    return up, down


@pytest.mark.parametrize("tracker, limit, after", [("dlib", 0.1, 0.21), ("mediapipe", 0.05, 0.04)])
def test_a_start_looking_down_is_not_the_gazes_rest(tracker: str, limit: float, after: float) -> None:
    """py-feat's wolfgang clip: the woman looks down while she cries (MediaPipe's own
    eyeLookDown > 0.5 on frames 20-130), then at the camera.  Where MediaPipe reads her
    looking ahead from frame 200 on (eyeLookUp < 0.1, eyeLookDown < 0.3), our eyeLookUp
    stays low: the rest is where she looks most, not her first frames' downward look (which
    read 0.28 with dlib's pupils and 0.15 with MediaPipe's irises before round 22).

    Round 24, the gaze's prior (GAZE_PRIOR): her downward start reads down (eyeLookDown on
    average >= 0.08 over frames 0-139 where MediaPipe reads > 0.5 (0.85): 0.16 dlib, 0.11
    MediaPipe, 0.17 / 0.094 since round 30; 0.016 and 0.008 with round 22's rest, which took
    that look as rest), and her first looks at the camera after it (frames 140-214, MediaPipe
    ahead) read eyeLookUp <= ``after`` on average (0.17 and 0.029, round 30 0.18 / 0.029; 0.27
    and 0.051 before); her first 15 frames with
    a gaze read no look more than 0.1 above MediaPipe's own (0.60 / 0.27 before round 22,
    the offsets from the eye corners' midpoint)."""
    from support.data import feat_clip, feat_dlib, feat_mediapipe

    from faced.devices.camera import open_input
    mp = feat_mediapipe(WOLFGANG)[0]
    tracked = mp if tracker == "mediapipe" else feat_dlib(WOLFGANG)[0]
    frames = [f.image for f in open_input(feat_clip(WOLFGANG)).frames()]
    assert len(frames) == len(tracked) == len(mp)
    mp_up, mp_down = _mp_looks(mp)
    assert (mp_down[20:130] > 0.5).mean() > 0.9          # she does look down at the start
    rt = Retargeter(_options())
    ours, down = np.full(len(frames), np.nan), np.full(len(frames), np.nan)
    first: list[float] = []              # the largest excess over MediaPipe's, first 15 frames with a gaze
    for i, (lm, frame) in enumerate(zip(tracked, frames)):
        res = rt.update(lm, i / 30, frame=frame)
        w = res.weights
        if res.gaze is not None:
            ours[i] = (w["eyeLookUpLeft"] + w["eyeLookUpRight"]) / 2
            down[i] = (w["eyeLookDownLeft"] + w["eyeLookDownRight"]) / 2
            if len(first) < 15:
                first.append(max(v - mp[i].blendshapes[k] for k, v in w.items() if k.startswith("eyeLook")))
    assert len(first) == 15 and max(first) <= 0.1, first
    k = np.arange(len(frames))
    start = (k < 140) & (mp_down > 0.5) & np.isfinite(down)
    assert start.sum() >= 100
    assert down[start].mean() >= 0.08, down[start].mean()
    ahead = (mp_up < 0.1) & (mp_down < 0.3) & np.isfinite(ours)
    soon = ahead & (k >= 140) & (k < 215)
    assert soon.sum() >= 40
    assert ours[soon].mean() <= after, ours[soon].mean()
    ahead &= k >= 200
    assert ahead.sum() >= 100
    assert ours[ahead].mean() <= limit, ours[ahead].mean()



_LOOKS = ("eyeLookInLeft", "eyeLookOutLeft", "eyeLookUpLeft", "eyeLookDownLeft",
          "eyeLookInRight", "eyeLookOutRight", "eyeLookUpRight", "eyeLookDownRight")


def _theirs(ref, ch: str, mirrored: bool) -> float:
    """MediaPipe's ``ch`` on frames seen mirrored or not (mirrored, its Left is our Right)."""
    if mirrored:
        ch = ch[:-4] + "Right" if ch.endswith("Left") else ch[:-5] + "Left"
    return ref.blendshapes[ch]


def _replay(tracked: list, frames: list, mirrored: bool = False, smooth: bool = True) -> list:
    """The pipeline's result per frame (the tracker's irises if it has them, else the pupils
    found in each frame), at 30 frames a second; ``mirrored``: the option (selfie view);
    ``smooth`` False: filters.enabled = false."""
    import dataclasses
    o = _options()
    rt = Retargeter(dataclasses.replace(o, mirrored=mirrored, filters=dataclasses.replace(o.filters, enabled=smooth)))
    return [rt.update(lm, i / 30, frame=frame) for i, (lm, frame) in enumerate(zip(tracked, frames))]


def _false_positives(results: list, mp: list, mirrored: bool = False) -> dict[str, float]:
    """bench.fidelity --gaze's FP: from 2 s in, where both see a face and a gaze is published,
    per eyeLook* the share of frames where ours reads > 0.3 while MediaPipe's reads < 0.1."""
    fp = dict.fromkeys(_LOOKS, 0)
    scored = 0
    for i, (res, ref) in enumerate(zip(results, mp)):
        if i < 60 or ref is None or res.gaze is None or not res.face:
            continue
        scored += 1
        for ch in _LOOKS:
            fp[ch] += res.weights[ch] > 0.3 and _theirs(ref, ch, mirrored) < 0.1
    assert scored >= 50
    return {ch: n / scored for ch, n in fp.items()}


def test_carphones_small_eyes_read_no_look_mediapipe_does_not_see(carphone_frames, carphone_dlib) -> None:
    """Round 30: carphone (176x144, eyes 9 px wide), dlib's points and the pupils found in his
    frames.  Looking down (MediaPipe's eyeLookDown 0.5-0.65, its eyeLookInLeft < 0.1), his left
    pupil is found in the inner corner's shadow and read eyeLookInLeft 0.3-0.5 (25 % of the
    frames) while his right eye read no look; the gaze is now one look for both eyes (the mean of
    the two, as the eyes move together and MediaPipe's own eyeLook* do): no channel reads a look
    MediaPipe does not see on more than 5 % of the frames (3.3 %; issue 9's bound for the rest)."""
    from faced.devices import trackers
    tracker = trackers.create("mediapipe")
    try:
        mp = [tracker.track(f, i / 30) for i, f in enumerate(carphone_frames)]
    finally:
        tracker.close()
    fp = _false_positives(_replay(carphone_dlib, carphone_frames), mp)
    assert max(fp.values()) <= 0.05, fp


@pytest.mark.parametrize("tracker,smooth", [("dlib", True), ("mediapipe", True), ("mediapipe", False)])
def test_a_look_aside_is_neither_the_rest_nor_held_through_a_closure(tracker: str, smooth: bool) -> None:
    """Round 30: py-feat's wolfgang reversed in time and mirrored: she starts laughing with her
    eyes to one side most of the time and ends with 4 s of lowered, closed eyes (MediaPipe's
    eyeBlink > 0.5 on both, frames 332-456), just after a look aside.  Before, the rest took her
    sideways look (each eye's h free for 150 samples) and that last look was kept through the
    whole closure (eyeLookIn/Out 0.47 with dlib's pupils, 0.52 with MediaPipe's irises):
    eyeLookInRight read a look MediaPipe does not see on 7.3 % / 13.1 % of the frames.  Now a
    closure longer than a blink (GAZE_HOLD_S) returns the yaw to rest: from 0.5 s into it no
    eyeLookIn/Out above 0.15 (0.10 / 0.02); and the two eyes' shared h stays within GAZE_LOOK_H
    of the prior: with dlib's pupils no channel over 5 % (2.4 %).  (With MediaPipe's irises 4.9 %:
    half of it the first 0.4 s of the closure, where MediaPipe's closed eyes read ahead.)  The same
    without the filters (filters.enabled = false): the gaze published through the closure, its yaw
    at rest (before, a hidden pupil's NaN went out unfiltered: no gaze at all from the first closed
    frame, the look aside left on the avatar)."""
    from support.data import feat_clip, feat_dlib, feat_mediapipe

    from faced.devices.camera import open_input
    mp = feat_mediapipe(WOLFGANG)[0][::-1]
    tracked = mp if tracker == "mediapipe" else feat_dlib(WOLFGANG)[0][::-1]
    frames = [f.image for f in open_input(feat_clip(WOLFGANG)).frames()][::-1]
    results = _replay(tracked, frames, mirrored=True, smooth=smooth)
    closed = np.array([ref is not None and min(ref.blendshapes["eyeBlinkLeft"], ref.blendshapes["eyeBlinkRight"]) > 0.5
                       for ref in mp])
    runs = np.flatnonzero(np.diff(np.concatenate([[0], closed.astype(int), [0]]))).reshape(-1, 2)
    start, end = max(runs.tolist(), key=lambda r: r[1] - r[0])          # her longest closure
    assert end - start >= 90, (start, end)
    sideways = [max(r.weights[c] for c in _LOOKS if "In" in c or "Out" in c)
                for r in results[start + 15:end] if r.gaze is not None]
    assert len(sideways) >= 60 and max(sideways) <= 0.15, (len(sideways), max(sideways, default=None))
    if tracker == "dlib":
        fp = _false_positives(results, mp, mirrored=True)
        assert max(fp.values()) <= 0.05, fp


def test_her_turned_heads_looks_are_read_in_the_head() -> None:
    """Round 34: wolfgang reversed in time and mirrored, MediaPipe's irises.  Her straight look with
    the head turned 0-17 deg (frames 262-310) sat at h +0.09 where her rest read -0.13: the irises'
    offsets in the image grow with the head's yaw (0.3-0.45 half widths per tan(yaw) at a fixed
    MediaPipe look), so a turned head with the eyes fixed in it read a look aside (eyeLookInRight over
    0.3 where MediaPipe reads < 0.1 on 4.9 % of the frames).  With the head's parallax taken off the
    offsets (GAZE_PARALLAX) no channel reads such a look on more than 4 % (2.9 %, eyeLookOutLeft; 3.2 % with
    round 35's gain, look_max 44: 5.1 % at 40)."""
    from support.data import feat_clip, feat_mediapipe

    from faced.devices.camera import open_input
    mp = feat_mediapipe(WOLFGANG)[0][::-1]
    frames = [f.image for f in open_input(feat_clip(WOLFGANG)).frames()][::-1]
    fp = _false_positives(_replay(mp, frames, mirrored=True), mp, mirrored=True)
    assert max(fp.values()) <= 0.04, fp
