"""The adaptive neutral's gaze (GazeRest): where the eyes look most of the time, not the
first frames' look (docs/fidelity.md round 22)."""

from __future__ import annotations

import numpy as np
import pytest

from faced.retarget.gaze import GazeRest
from faced.retarget.options import NeutralOptions, RetargetOptions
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


def _options() -> RetargetOptions:
    return RetargetOptions(neutral=NeutralOptions(load_at_start=False, save_on_capture=False))


def _mp_looks(tracked: list) -> tuple[np.ndarray, np.ndarray]:
    up = np.array([np.nan if lm is None else (lm.blendshapes["eyeLookUpLeft"] + lm.blendshapes["eyeLookUpRight"]) / 2
                   for lm in tracked])
    down = np.array([np.nan if lm is None else
                     (lm.blendshapes["eyeLookDownLeft"] + lm.blendshapes["eyeLookDownRight"]) / 2 for lm in tracked])
    return up, down


@pytest.mark.parametrize("tracker, limit", [("dlib", 0.1), ("mediapipe", 0.05)])
def test_a_start_looking_down_is_not_the_gazes_rest(tracker: str, limit: float) -> None:
    """py-feat's wolfgang clip: the woman looks down while she cries (MediaPipe's own
    eyeLookDown > 0.5 on frames 20-130), then at the camera.  Where MediaPipe reads her
    looking ahead from frame 200 on (eyeLookUp < 0.1, eyeLookDown < 0.3), our eyeLookUp
    stays low: the rest is where she looks most, not her first frames' downward look (which
    read 0.28 with dlib's pupils and 0.15 with MediaPipe's irises before round 22)."""
    from support.data import feat_clip, feat_dlib, feat_mediapipe

    from faced.devices.camera import open_input
    mp = feat_mediapipe(WOLFGANG)[0]
    tracked = mp if tracker == "mediapipe" else feat_dlib(WOLFGANG)[0]
    frames = [f.image for f in open_input(feat_clip(WOLFGANG)).frames()]
    assert len(frames) == len(tracked) == len(mp)
    mp_up, mp_down = _mp_looks(mp)
    assert (mp_down[20:130] > 0.5).mean() > 0.9          # she does look down at the start
    rt = Retargeter(_options())
    ours = np.zeros(len(frames))
    for i, (lm, frame) in enumerate(zip(tracked, frames)):
        w = rt.update(lm, i / 30, frame=frame).weights
        ours[i] = (w.get("eyeLookUpLeft", 0.0) + w.get("eyeLookUpRight", 0.0)) / 2
    ahead = np.zeros(len(frames), dtype=bool)
    ahead[200:] = True
    ahead &= (mp_up < 0.1) & (mp_down < 0.3)
    assert ahead.sum() >= 100
    assert ours[ahead].mean() <= limit, ours[ahead].mean()
