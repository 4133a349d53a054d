"""One Euro settings per tracker (docs/fidelity.md round 36): MediaPipe's points, far less
noisy than dlib's, get their own (bench.fidelity --tune-filters --mediapipe); dlib's stay;
a user's explicit region table wins."""

from __future__ import annotations

import numpy as np
import pytest

from faced import schema
from faced.retarget.options import FilterOptions

pytestmark = pytest.mark.filterwarnings("ignore")


def test_mediapipe_points_use_their_own_filters_unless_the_config_sets_a_region() -> None:
    f = schema.build(FilterOptions, {"mediapipe": {"mouth": {"beta": 5.0, "d_cutoff": 3.0}}}, "filters")
    assert f.for_tracker("dlib") is f and f.for_tracker("") is f and f.for_tracker("replay") is f
    used = f.for_tracker("mediapipe")
    assert (used.mouth.min_cutoff, used.mouth.beta, used.mouth.d_cutoff) == (2.0, 5.0, 3.0)
    assert used.head == f.head and used.brows == f.mediapipe.brows
    # a config that also sets the mouth: its table wins on MediaPipe's points too (the other
    # regions left at their defaults still take MediaPipe's)
    own = schema.build(FilterOptions, {"mouth": {"beta": 0.4}, "mediapipe": {"mouth": {"beta": 5.0}}}, "filters")
    on_mp = own.for_tracker("mediapipe")
    assert (on_mp.mouth.min_cutoff, on_mp.mouth.beta, on_mp.mouth.d_cutoff) == (2.0, 0.4, 1.0)
    assert on_mp.eyes == own.mediapipe.eyes
    off = schema.build(FilterOptions, {"per_tracker": False, "mediapipe": {"mouth": {"beta": 5.0}}}, "filters")
    assert off.for_tracker("mediapipe") is off


def _weights(opts, frames) -> np.ndarray:
    from faced import channels
    from faced.retarget.pipeline import Retargeter
    rt = Retargeter(opts)
    names = list(channels.ARKIT_NAMES)
    out = np.zeros((len(frames), len(names)))
    for k, (t, lm) in enumerate(frames):
        for n, v in rt.update(lm, t).weights.items():
            out[k, names.index(n)] = v
    return out


def test_the_frames_tracker_picks_the_filter_settings() -> None:
    """carphone on MediaPipe's own points (the cached track, bench.fidelity's mp-aus frames,
    Landmarks.extra["tracker"] = "mediapipe"): `filters.mediapipe.mouth` is what smooths the
    mouth there, exactly as the same values in `filters.mouth` with per_tracker off; the same
    points without the tracker's name (dlib's, a replay) keep the `filters.mouth` settings."""
    import dataclasses

    from bench._clips import CLIPS, load_clip
    from bench.fidelity import _options, _variant
    clip = load_clip(*next(c for c in CLIPS if c[0] == "carphone"), log=lambda *a: None)
    frames, _ = _variant(clip, False, "mediapipe")
    assert sum(lm is not None and lm.extra.get("tracker") == "mediapipe" for _, lm in frames) > 100
    base = _options("mp-aus")
    fast = {"min_cutoff": 0.5, "beta": 5.0, "d_cutoff": 3.0}
    f = base.filters
    mp_own = dataclasses.replace(base, filters=dataclasses.replace(
        f, mediapipe=dataclasses.replace(f.mediapipe, mouth=dataclasses.replace(f.mediapipe.mouth, **fast))))
    by_hand = dataclasses.replace(base, filters=dataclasses.replace(
        f, per_tracker=False, mouth=dataclasses.replace(f.mouth, **fast)))
    a, b, today = _weights(mp_own, frames), _weights(by_hand, frames), _weights(base, frames)
    assert np.array_equal(a, b)
    assert np.abs(a - today).max() > 0.02, np.abs(a - today).max()
    unnamed = [(t, None if lm is None else dataclasses.replace(lm, extra={k: v for k, v in lm.extra.items()
                                                                         if k != "tracker"}))
               for t, lm in frames]
    assert np.array_equal(_weights(mp_own, unnamed), _weights(base, unnamed))
