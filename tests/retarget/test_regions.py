"""The mouth held by the tracker's own fit-quality cue (faced.retarget.regions,
``fit_spread``): the rule on known sequences, and on real clips tracked by dlib
(py-feat's WolfgangLanger_Pexels.mp4 with a hand over her mouth, single_face.mp4 clean)."""

from __future__ import annotations

import dataclasses

import numpy as np

from faced.retarget.options import NeutralOptions, RetargetOptions
from faced.retarget.pipeline import Retargeter
from faced.retarget.regions import RegionGuard


def spread(mouth: float) -> tuple[float, float, float, float]:
    return (0.0, 0.0, 0.0, mouth)


def test_the_mouth_is_held_by_the_median_spread_with_a_release_below_the_limit() -> None:
    g = RegionGuard(spread_limit=0.01, spread_frames=5, spread_release=0.7)
    # one frame far above the limit is not enough: the median of five decides
    assert [g.spread_held(spread(v)) for v in (0.002, 0.002, 0.002, 0.05, 0.002)] == [False] * 5
    # window (0.002, 0.002, 0.05, 0.002, 0.02): median 0.002; then 0.02 is three of five
    held = [g.spread_held(spread(v)) for v in (0.02, 0.02, 0.02)]
    assert held == [False, True, True]
    # held: released only below 0.7 of the limit
    assert [g.spread_held(spread(v)) for v in (0.008,) * 5] == [True] * 5
    assert g.spread_held(None) is True            # a frame without a sample keeps the decision
    assert [g.spread_held(spread(v)) for v in (0.006,) * 3] == [True, True, False]
    # a tracker without the cue, or the cue off, holds nothing
    assert g.spread_held(None) is False
    off = RegionGuard(spread_limit=0.0)
    assert not any(off.spread_held(spread(1.0)) for _ in range(10))
    g.reset()
    assert [g.spread_held(spread(0.02)) for _ in range(3)] == [True] * 3  # a fresh window: the medians seen


def test_each_sample_weighs_the_frames_it_stands_for() -> None:
    """dlib samples one frame in 8 and every frame while the spread is high; the median is
    over the last 16 frames, each sample weighing the frames up to the next one.  A clean
    face's burst of five high samples one frame apart stands for 5 of those 16 frames, so it
    is not held (the old median of the last samples, 4 low and 5 high, held it: on
    bench.process's clean video 53 of 1200 frames were held so, 0 now).  A spread that stays
    high (a hand) is held once it fills more than half the window: on its 9th frame."""
    def feed(g: RegionGuard, v: float, gap: int) -> bool:
        for _ in range(gap - 1):
            g.spread_held(None)
        return g.spread_held(spread(v))

    def guard() -> RegionGuard:
        g = RegionGuard(spread_limit=0.016, spread_frames=16, spread_release=0.7)
        assert not any(feed(g, 0.008, 8) for _ in range(4))
        return g
    g = guard()
    assert [feed(g, 0.03, 1) for _ in range(5)] == [False] * 5
    assert not feed(g, 0.008, 1) and not feed(g, 0.008, 8)
    hand = guard()
    assert [feed(hand, 0.03, 1) for _ in range(12)] == [False] * 8 + [True] * 4
    # released below 0.7 of the limit, over the same window
    assert [feed(hand, 0.008, 1) for _ in range(10)].index(False) == 7     # half the window low


def test_a_held_mouth_is_released_between_samples() -> None:
    """Held, then two low samples (the tracker's alert ends, the next sample is 12 frames
    away): the newest low sample stands for each frame without a sample, so the mouth is
    released once the low ones fill half of the 16-frame window, not at the next sample
    (bench.process's video, luma decoded: 34 -> 21 frames held at carphone's shout)."""
    g = RegionGuard(spread_limit=0.016, spread_frames=16, spread_release=0.7)
    assert [g.spread_held(spread(0.04)) for _ in range(12)][-1]
    assert g.spread_held(spread(0.008)) and g.spread_held(spread(0.008))
    gaps = [g.spread_held(None) for _ in range(11)]
    assert gaps[0] and not gaps[-1] and gaps.index(False) == 5      # 2 + 6 of 16 low frames
    assert not g.spread_held(None)                                 # and it stays released
    no_sample = RegionGuard(spread_limit=0.016, spread_frames=16, spread_release=0.7)
    assert not any(no_sample.spread_held(None) for _ in range(5))   # nothing to stand for


def test_the_held_mouth_keeps_its_last_good_values_and_fades() -> None:
    from faced.retarget import action_units as au
    from faced.retarget.regions import _AU_REGION
    g = RegionGuard(limit=3.0, hold_s=0.6, spread_limit=0.01, spread_frames=1)
    d_max = np.ones(len(au.AU_TABLE))
    raw = np.zeros(len(au.AU_TABLE))
    measures = np.ones(64)
    rest = np.ones(64)
    good = np.full(au.N_AUS, 0.5)
    out, names = g.frame(good.copy(), raw, d_max, measures, rest, 0.0, spread(0.001))
    assert names == [] and np.array_equal(out, good)
    mouth = _AU_REGION == 3
    for t, k in ((0.1, 1.0), (0.4, 0.5), (0.8, 0.0)):
        out, names = g.frame(np.full(au.N_AUS, 0.9), raw, d_max, measures, rest, t, spread(0.05))
        assert names == ["mouth"]
        assert np.allclose(out[mouth], 0.5 * k) and np.allclose(out[~mouth], 0.9)


def _run(track, limit: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    o = RetargetOptions(neutral=NeutralOptions(load_at_start=False, save_on_capture=False))
    if limit is not None:
        o = dataclasses.replace(o, robust=dataclasses.replace(o.robust, fit_spread_limit=limit))
    rt = Retargeter(o)
    held, frown = [], []
    for i, lm in enumerate(track):
        res = rt.update(lm, i / 30)
        held.append("mouth" in res.implausible)
        frown.append(max(res.weights["mouthFrownLeft"], res.weights["mouthFrownRight"]))
    return np.array(held), np.array(frown)


def test_a_hand_over_the_mouth_holds_the_mouth(wolfgang_dlib) -> None:
    """wolfgang, frames 100-228: her fingers lie across her mouth corner and dlib puts lip
    points on them; MediaPipe reads no frown there.  With the fit spread the mouth is held in
    every one of those frames (measured 100 %; 5 % by the shape checks alone) and no frown
    reaches 0.3 (0.55 and 14 frames without it); frames 0-55 (no hand) are never held."""
    held, frown = _run(wolfgang_dlib)
    assert held[100:229].mean() >= 0.9, held[100:229].mean()
    assert frown[100:229].max() < 0.3, frown[100:229].max()
    assert not held[:56].any()
    old_held, old_frown = _run(wolfgang_dlib, limit=0.0)
    assert old_held[100:229].mean() < 0.5 and old_frown[100:229].max() > 0.3   # what the cue changes


def test_a_clean_face_is_never_held(single_face_dlib) -> None:
    held, _ = _run(single_face_dlib)
    assert len(held) == 72 and not held.any()
