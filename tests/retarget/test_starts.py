"""Starts away from the front (issue 9 item 1, "within 3 s of the first face, weights must be usable
whatever the start"): bench.startup's turned and looking-down starts on MediaPipe's canonical face
(independent of faced's model), played as the bench plays them (today's defaults, filters on, no
calibration), and a turned start that meets the front with a frown.  docs/fidelity.md, round 27.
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
@pytest.mark.parametrize("name", ["head turned 25 deg", "looking down 15 deg (pitch)"])
def test_a_start_away_from_the_front_is_at_rest_soon_after_the_head_comes_to_it(face3, name, hold) -> None:
    """The warm-up template of a turned or pitched start is frontalised with the model's depths,
    not the person's, and the rests learned on it hold that: before, looking down for 6 s read
    browInnerUp 0.29-0.36 for 6 s after the head came up, then mouthClose 0.10-0.14 for good, and
    the turned head jawLeft 0.15-0.17 and a late mouthSmileLeft 0.11 (at rest 9.3 s after).  The
    warm-up is taken again once the head is held calm nearer the front: every weight <= 0.1 from
    3 s after (measured 0.0-0.7 s) on seeds 3 and 5."""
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
        return startup.project(startup._open_jaw(f3, 10.0 * (1 + 0.3 * np.sin(2 * np.pi * t * 30 / 50))), pose)

    start = startup.Start("turned, then a frontal open jaw", (), shape)
    for seed in (3, 5):
        row = startup.play_start(start, face3, 9.0, seed=seed)
        assert row["windows"][0][0] <= 0.6, (seed, row)
        assert row["settled"] is not None and row["settled"] <= 3.0, (seed, row)
