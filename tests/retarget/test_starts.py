"""Starts away from the front (issue 9 item 1, "within 3 s of the first face, weights must be usable
whatever the start"): bench.startup's turned and looking-down starts on MediaPipe's canonical face
(independent of faced's model), played as the bench plays them (today's defaults, filters on, no
calibration), a turned start that meets the front with a frown, and a usual pose away from the front.
docs/fidelity.md, rounds 27 and 33.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from bench import startup

_BY_NAME = {s.name: s for s in startup.STARTS}


@pytest.fixture(scope="module")
def face3(face_landmarker_task: Path) -> np.ndarray:
    """(68, 3) mm: the task's canonical mesh at the 68 points (as bench.startup.canonical reads it)."""
    from faced.devices.trackers.mediapipe_face import canonical_face
    return canonical_face(face_landmarker_task)


@pytest.mark.parametrize("hold", [6.0, 2.0])
@pytest.mark.parametrize("name", ["head turned 25 deg", "looking down 15 deg (pitch)", "looking down 10 deg (pitch)",
                                  "looking down 12 deg (pitch)"])
def test_a_start_away_from_the_front_is_at_rest_soon_after_the_head_comes_to_it(face3, name, hold) -> None:
    """The warm-up template of a turned or pitched start is frontalised with the model's depths,
    not the person's, and the rests learned on it hold that: before, looking down for 6 s read
    browInnerUp 0.29-0.36 for 6 s after the head came up, then mouthClose 0.10-0.14 for good, and
    the turned head jawLeft 0.15-0.17 and a late mouthSmileLeft 0.11 (at rest 9.3 s after).  The
    warm-up is taken again once the head is held calm nearer the front: every weight <= 0.1 from
    3 s after (measured 0.0-0.7 s) on seeds 3 and 5.  Looking down only 10-12 deg reads 6.2-7.5 deg
    from the model's front against the front's own 5.2 (rest_stage.OFF_FRONT, NEARER: not retaken
    before round 33, browInnerUp 0.15-0.26 and at rest 5.9-8.3 s after a 6 s start); since round 33
    a template within OFF_FRONT is retaken where the head is held MOVED deg from it and no farther
    from the front (measured 0.6-0.7 s)."""
    for seed in (3, 5):
        row = startup.play_start(_BY_NAME[name], face3, hold, seed=seed)
        assert row["settled"] is not None and row["settled"] <= 3.0, (seed, row)


def test_a_turned_start_that_meets_the_front_with_a_frown_waits_for_a_calm_face(face3) -> None:
    """Turned 25 deg for 6 s, then frontal with the brows lowered (0.12 ES, wobbling) for 3 s, then at
    rest: the warm-up is not taken again on the frown (its brows would be the brows' rest, and the
    relaxed brows then read browInnerUp 0.95, at rest 4.0 s after) but on the calm face after it:
    every weight <= 0.1 from 3 s after relaxing (measured 0.1 s; before any retake: 6.3 s,
    mouthSmileLeft 0.11 at 6-12 s)."""
    pose = startup.POSE

    def shape(f3: np.ndarray, t: float) -> np.ndarray:
        if t < 6.0:
            return startup.project(f3, (pose[0] + 25 + 2 * np.sin(t), pose[1], 0.0))
        return startup.brows(startup.project(f3, pose), 0.12 * (1 + 0.3 * np.sin(2 * np.pi * t * 30 / 50)))

    start = startup.Start("turned, then a frontal frown", (), shape)
    for seed in (3, 5):
        row = startup.play_start(start, face3, 9.0, seed=seed)
        assert row["other"][0] > 0.3 and row["other"][1].startswith("browDown"), row["other"]   # the frown is read
        assert row["settled"] is not None and row["settled"] <= 3.0, (seed, row)


def test_a_turned_start_that_meets_the_front_with_the_jaw_open_waits_for_it_to_close(face3) -> None:
    """Turned 25 deg for 6 s, then frontal with the jaw held open (10 deg, wobbling) for 3 s, then at
    rest: the warm-up is not taken again with the lips apart (the calm test's AU27 term; without it
    the open jaw is the template and the closed mouth reads mouthShrugLower 0.95-0.98 in the first
    second after; with it 0.32-0.35, at rest 0.7 s after, seeds 3 and 5)."""
    pose = startup.POSE

    def shape(f3: np.ndarray, t: float) -> np.ndarray:
        if t < 6.0:
            return startup.project(f3, (pose[0] + 25 + 2 * np.sin(t), pose[1], 0.0))
        return startup.project(startup.open_jaw(f3, 10.0 * (1 + 0.3 * np.sin(2 * np.pi * t * 30 / 50))), pose)

    start = startup.Start("turned, then a frontal open jaw", (), shape)
    for seed in (3, 5):
        row = startup.play_start(start, face3, 9.0, seed=seed)
        assert row["windows"][0][0] <= 0.6, (seed, row)
        assert row["settled"] is not None and row["settled"] <= 3.0, (seed, row)


def test_a_pucker_start_is_no_stretch_after_it(face3) -> None:
    """A pucker held from the first frame (the mouth 15 % narrower, 6 s), then at rest: the warm-up's
    narrow mouth puts the stretch's sideways rests (AU20, round 29) inside the neutral corners, and
    the calm face after it lifts them (their 0.65 quantile over the last clearly neutral samples,
    baseline.py): every weight <= 0.1 from 2 s after (measured 1.0 s on seeds 3 and 5).  Without that
    lift the relaxed mouth read mouthStretch 0.21-0.28 for 6 s (at rest 6.7 s after)."""
    for seed in (3, 5):
        row = startup.play_start(_BY_NAME["pucker (mouth 15 % narrower)"], face3, 6.0, seed=seed)
        assert row["settled"] is not None and row["settled"] <= 2.0, (seed, row)


def _play(shape, face3: np.ndarray, seconds: float, seed: int, lost=range(0)) -> tuple[np.ndarray, np.ndarray]:
    """bench.startup's way of playing a start, no face on the frames in ``lost``: per frame, the
    weights and the retakes so far."""
    _, ws, takes, _ = startup.play(shape, face3, seconds, seed, lost)
    return ws, takes


def _turned(until: float, yaw: float = 25.0):
    pose = startup.POSE
    return lambda f3, t: startup.project(f3, (pose[0] + yaw + 2 * np.sin(t), pose[1], 0.0) if t < until else pose)


def test_a_turned_head_is_not_retaken_on_its_own_wobble(face3) -> None:
    """Turned 25 deg (+-2 deg) for 6 s, then frontal: the warm-up is taken again once, on the frontal
    face, not while the head still wobbles about its first pose (rest_stage.NEARER: with 0 seed 3 is
    retaken at 3.5, 4.2 and 4.8 s, on the wobble's near side, and once more at the front)."""
    for seed in (3, 5):
        _, takes = _play(_turned(6.0), face3, 8.0, seed)
        assert takes[int(6.0 * startup.RATE) - 1] == 0 and takes[-1] == 1, (seed, np.nonzero(np.diff(takes))[0])


def test_the_retake_is_past_the_new_rests_first_samples(face3) -> None:
    """Turned 25 deg for 6 s, then frontal: the retake's frames (rest_stage.RETAKE_FRAMES) are more than
    the smile's own-samples count, so the new rest's first second is not the smile's prior: every
    weight <= 0.2 in the first second after (measured 0.09-0.11 jawLeft; with 10 frames mouthSmileLeft
    0.27-0.28)."""
    for seed in (3, 5):
        row = startup.play_start(_BY_NAME["head turned 25 deg"], face3, 6.0, seed=seed)
        assert row["windows"][0][0] <= 0.2, (seed, row["windows"])


def _down(until: float, pitch: float = 12.0):
    pose = startup.POSE
    return lambda f3, t: startup.project(f3, (pose[0], pose[1] - pitch + 2 * np.sin(t), 0.0) if t < until else pose)


@pytest.mark.parametrize("start", [_turned, _down], ids=["turned 25 deg", "looking down 12 deg"])
def test_no_retake_after_the_first_minute(face3, start) -> None:
    """A head turned 25 deg (round 27's rule) or looking down 12 deg (round 33's, within OFF_FRONT) for
    61 s before it comes to the front is not retaken (rest_stage.RETAKE_WITHIN, 1800 measured frames
    from the first weights: by then the rests have learned the person's usual pose); for 6 s, it is."""
    for until, want in ((61.0, 0), (6.0, 1)):
        _, takes = _play(start(until), face3, until + 2.0, 3)
        assert takes[-1] == want, (until, takes[-1])


def test_a_face_loss_ends_the_retakes_frames_in_a_row(face3) -> None:
    """Turned 25 deg for 6 s, then frontal with the face lost for 1 s after 15 frames: the retake's 20
    frames in a row are counted again from the face's return (it comes back at a pose of its own, solved
    afresh), not 15 before the loss and 5 after (before: the retake 5 frames after the return)."""
    start = int(6.0 * startup.RATE)
    back = start + 15 + 30
    for seed in (3, 5):
        _, takes = _play(_turned(6.0), face3, 9.0, seed, lost=range(start + 15, back))
        first = int(np.argmax(takes > 0))
        assert takes[-1] == 1 and first >= back + 19, (seed, first - back)


def test_a_usual_pose_away_from_the_front_is_kept_and_reads_its_expressions(face3) -> None:
    """A person whose usual pose is 12 deg down (a laptop's camera below the face), +-2 deg, for the
    whole run: the template taken there is their rest (it is never retaken on the head's own wobble:
    rest_stage.MOVED, with 1 or 1.25 seed 3 is retaken 1.7 s in, with 1.5 not), their frown and smile
    read as at the front (measured frown 0.69 / smile 0.53 median, at the front 0.62 / 0.62) and the
    rests between them stay at rest (measured <= 0.01)."""
    pose, down = startup.POSE, startup.USUAL_DOWN
    for seed in (3, 5):
        _, takes = _play(lambda f3, t: startup.project(f3, (pose[0], pose[1] - down + 2 * np.sin(t), 0.0)),
                         face3, 20.0, seed)
        assert takes[-1] == 0, (seed, np.nonzero(np.diff(takes))[0])
        rows = startup.play_usual(face3, startup.USUAL_DOWN, seed=seed)
        by = {r["phase"]: r for r in rows}
        assert by["frown"]["own"][0] >= 0.4 and by["smile"]["own"][0] >= 0.35, (seed, rows)
        for phase in ("rest", "rest after the frown", "rest after the smile"):
            assert by[phase]["other"][0] <= 0.1, (seed, phase, by[phase])
        assert by["frown"]["other"][0] <= 0.3 and by["smile"]["other"][0] <= 0.45, (seed, rows)


def test_a_frontal_start_is_not_retaken_where_the_head_looks_down_later(face3) -> None:
    """Frontal for 4 s, then 12 deg down (+-2) for 4 s, then frontal: the head is held far from the
    template's pose (rest_stage.MOVED) but down, and no nearer the front, so the frontal template is
    kept (since review 8 only a head come up is taken again; before, rest_stage.NEARER_MIN kept it:
    without both the look down is taken as the template, and the frontal face after it reads
    browInnerUp 0.29 for 3 s): browInnerUp <= 0.1 after the head comes up (measured
    0.00; what is left there, mouthClose 0.11-0.12 for 8 s, is the pose ridge's first look down:
    round 26, defect 4 (b), as before this round)."""
    from faced import channels
    inner = list(channels.ARKIT_NAMES).index("browInnerUp")
    pose = startup.POSE

    def shape(f3: np.ndarray, t: float) -> np.ndarray:
        down = 12.0 + 2 * np.sin(t) if 4.0 <= t < 8.0 else 0.0
        return startup.project(f3, (pose[0], pose[1] - down, 0.0))

    for seed in (3, 5):
        w, takes = _play(shape, face3, 16.0, seed)
        assert takes[-1] == 0, (seed, np.nonzero(np.diff(takes))[0])
        assert w[int(8.0 * startup.RATE):, inner].max() <= 0.1, (seed, w[int(8.0 * startup.RATE):, inner].max())


@pytest.mark.parametrize("glance", [(-7.0, -7.0, 0.5), (-8.0, 0.0, 2.0)], ids=["down at the desk, left", "turned left"])
def test_a_frontal_start_is_not_retaken_on_a_glance(face3, glance) -> None:
    """Frontal for 4 s, then a glance held 2 s: 7 deg to the left and 7 down (notes on the desk, +-0.5 deg),
    or 8 to the left (+-2); then frontal.  The front reads (4.2, 3.1) deg from the model's front on the
    canonical face, and both glances are MOVED (6) deg from it and nearer the model's front (the left is
    the side the yaw offset is not on): round 33's rule retook the frontal template on them (seeds 3 and
    5, 0.6 s into the glance; the desk's template then read browInnerUp 0.11-0.12 at the front).  Since
    review 8 only a head that comes *up* MOVED deg from the template is taken again (the looking-down
    start the rule is for): no retake, every weight <= 0.1 after the glance (measured 0.05)."""
    pose = startup.POSE
    yaw, pitch, amp = glance

    def shape(f3: np.ndarray, t: float) -> np.ndarray:
        if 4.0 <= t < 6.0:
            return startup.project(f3, (pose[0] + yaw + amp * np.cos(1.3 * t), pose[1] + pitch + amp * np.sin(t), 0.0))
        return startup.project(f3, pose)

    for seed in (3, 5):
        w, takes = _play(shape, face3, 12.0, seed)
        assert takes[-1] == 0, (seed, np.nonzero(np.diff(takes))[0])
        assert w[int(6.0 * startup.RATE):].max() <= 0.1, (seed, w[int(6.0 * startup.RATE):].max())


def test_a_frontal_start_is_not_retaken_where_the_head_looks_up_later(face3) -> None:
    """Frontal for 4 s, then 12 deg up (+-2) for 4 s (a monitor above the camera), then frontal: the head
    comes up far from the template's pose (rest_stage.MOVED) but farther from the model's front
    (rest_stage.NEARER_MIN: without it the look up is taken as the template), so the frontal template is
    kept."""
    pose = startup.POSE

    def shape(f3: np.ndarray, t: float) -> np.ndarray:
        up = 12.0 + 2 * np.sin(t) if 4.0 <= t < 8.0 else 0.0
        return startup.project(f3, (pose[0], pose[1] + up, 0.0))

    for seed in (3, 5):
        w, takes = _play(shape, face3, 12.0, seed)
        assert takes[-1] == 0, (seed, np.nonzero(np.diff(takes))[0])
        assert w[int(8.0 * startup.RATE):].max() <= 0.1, (seed, w[int(8.0 * startup.RATE):].max())
