"""The brows at start-up (issue 9 item 1, "within 3 s of the first face, weights must be usable whatever
the start"): a frown held from the first frame is the brows' rest while it lasts (real neutral brows sit
-0.12..+0.24 ES from the prior, so no band tells it from low brows), but once the face relaxes toward the
prior the rest follows the newest frames, not the whole window; a brow movement away from the prior is
never followed.  bench.startup's starts on MediaPipe's canonical face, as the bench plays them (today's
defaults, filters on, no calibration).  docs/fidelity.md, round 32.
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
@pytest.mark.parametrize("name", ["frown (brows 0.12 ES down)", "sad mouth and a frown (brows 0.08 ES down)"])
def test_a_frown_held_from_the_start_is_at_rest_soon_after_it_ends(face3, name, hold) -> None:
    """Before, the relaxed brows read browInnerUp 0.6-1.0 for 7 s after a 6 s frown (the frame-weighted
    window's median is the frown until the neutral outweighs it), 2.3-2.4 s after a 2 s one; now every
    weight is <= 0.1 from 3 s after relaxing, and from no later than the frown lasted (measured 1.0 s,
    seeds 3 and 5)."""
    for seed in (3, 5):
        row = startup.play_start(_BY_NAME[name], face3, hold, seed=seed)
        assert row["settled"] is not None and row["settled"] <= min(3.0, hold), (seed, row)


def _play(face3: np.ndarray, shape, seconds: float, seed: int) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """(t, weights (n, channels), channel names): ``shape(f3, t)`` through a new Retargeter, 0.3 px jitter."""
    from faced import channels
    from faced.retarget.pipeline import Retargeter
    from faced.retarget.types import Landmarks
    names = list(channels.ARKIT_NAMES)
    rt = Retargeter(startup._options())
    rng = np.random.default_rng(seed)
    ts, ws = [], []
    for i in range(int(round(seconds * startup.RATE))):
        t = i / startup.RATE
        p = shape(face3, t)
        res = rt.update(Landmarks(p + rng.normal(0, startup.JITTER, p.shape), 1.0, startup.SIZE, t), t)
        ts.append(t)
        ws.append([res.weights.get(n, 0.0) for n in names])
    return np.asarray(ts), np.asarray(ws), names


def test_a_brow_raise_held_after_a_neutral_start_is_still_read(face3) -> None:
    """8 s at rest, then the brows raised by 0.12 ES, wobbling, for 5 s: the raise is away from the prior
    (this face's brows rest at it, inner and outer within 0.003 and 0.065 ES), so the rest does not follow
    it, and its last 2 s still read browInnerUp (their median >= 0.5; measured 1.00).  Following the newest
    frames whichever way they hold takes the raise as the rest within ~1 s.  (A lowering held as long is
    the brow lowerer's rest by its own 0.2 quantile, as before: not this test's.)"""
    lower, own = -0.12, ("browInnerUp",)
    pose = startup.POSE

    def shape(f3: np.ndarray, t: float) -> np.ndarray:
        p = startup.project(f3, pose)
        return p if t < 8.0 else startup.brows(p, lower * (1 + 0.3 * np.sin(2 * np.pi * t / 1.7)))

    for seed in (3, 5):
        ts, w, names = _play(face3, shape, 13.0, seed)
        late = w[ts >= 11.0][:, [names.index(c) for c in own]].mean(axis=1)
        assert np.median(late) >= 0.5, (seed, float(np.median(late)))
