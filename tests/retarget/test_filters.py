"""One Euro filter properties and the presence fade."""

from __future__ import annotations

import math

import numpy as np
import pytest

from faced.retarget.filters import OneEuro, Presence

RATE = 60.0


def run(f: OneEuro, xs: np.ndarray, rate: float = RATE) -> np.ndarray:
    return np.array([f(x, i / rate) for i, x in enumerate(xs)])


def test_first_sample_passes_and_constant_input_stays_constant() -> None:
    f = OneEuro(3, 1.0, 0.5)
    out = run(f, np.tile([0.2, 0.5, -3.0], (100, 1)))
    assert np.allclose(out, [0.2, 0.5, -3.0])


def test_matches_the_published_recurrence_for_one_channel() -> None:
    """Against the recurrence written out step by step (Casiez et al. 2012)."""
    rng = np.random.default_rng(0)
    xs = np.cumsum(rng.normal(0, 0.05, 200))
    mc, beta, dc = 1.2, 0.7, 1.0
    f = OneEuro(1, mc, beta, dc)
    got = run(f, xs[:, None])[:, 0]

    def alpha(cut, dt):
        tau = 1 / (2 * math.pi * cut)
        return 1 / (1 + tau / dt)
    x_hat, dx_hat = xs[0], 0.0
    want = [x_hat]
    for i in range(1, len(xs)):
        dt = 1 / RATE
        dx = (xs[i] - x_hat) / dt
        dx_hat = dx_hat + alpha(dc, dt) * (dx - dx_hat)
        x_hat = x_hat + alpha(mc + beta * abs(dx_hat), dt) * (xs[i] - x_hat)
        want.append(x_hat)
    assert np.allclose(got, want, rtol=1e-12, atol=1e-12)


def test_step_response_is_monotonic_and_converges() -> None:
    f = OneEuro(1, 1.0, 0.0)
    xs = np.r_[np.zeros(10), np.ones(300)][:, None]
    out = run(f, xs)[:, 0]
    assert np.all(np.diff(out) >= -1e-15) and out.max() <= 1.0
    assert out[-1] == pytest.approx(1.0, abs=1e-3)


def test_lower_min_cutoff_smooths_more_and_beta_cuts_lag() -> None:
    """With beta 0 the filter is a first-order low-pass at min_cutoff: on white noise of
    sigma 0.05 its output settles to sigma sqrt(a / (2 - a)), a = 1 / (1 + tau / dt),
    tau = 1 / (2 pi fc) (0.0062, 0.0112, 0.0228 at 0.3, 1, 5 Hz; 60 Hz).  Measured after
    the start-up (the first sample passes unfiltered and decays with tau, 0.53 s at 0.3 Hz;
    from the whole run a large first sample flipped the order on 2 of 18 draws): 17 s after
    3 s (5.7 tau), on 12 draws.  Each draw strictly ordered (the same noise through all
    three; theory's ratios 1.8 and 2.0, 480 draws never below 1.48), and the output's RMS
    over the 12 draws within 25 % of that level (worst of 40 groups of 12: 10.7 %, at
    0.3 Hz).  Then a fast move: more beta, less lag."""
    level = {mc: 0.05 * math.sqrt(a / (2 - a)) for mc in (0.3, 1.0, 5.0)
             for a in [1 / (1 + RATE / (2 * math.pi * mc))]}
    power: dict[float, list[float]] = {mc: [] for mc in level}
    for seed in range(1, 13):
        noise = np.random.default_rng(seed).normal(0, 0.05, (1200, 1))
        jitter = {mc: run(OneEuro(1, mc, 0.0), noise)[180:].std() for mc in level}
        assert jitter[0.3] < jitter[1.0] < jitter[5.0] < noise.std(), (seed, jitter)
        for mc, j in jitter.items():
            power[mc].append(j * j)
    for mc, want in level.items():
        assert math.sqrt(np.mean(power[mc])) == pytest.approx(want, rel=0.25), mc
    ramp = np.linspace(0, 10, 120)[:, None]            # a fast move
    lag = {b: float(ramp[-1, 0] - run(OneEuro(1, 0.5, b), ramp)[-1, 0]) for b in (0.0, 0.1, 1.0)}
    assert lag[1.0] < lag[0.1] < lag[0.0]


def test_channels_are_independent_with_their_own_parameters() -> None:
    rng = np.random.default_rng(2)
    x = rng.normal(0, 1, (300, 2))
    both = run(OneEuro(2, [0.5, 3.0], [0.0, 0.2]), x)
    a = run(OneEuro(1, 0.5, 0.0), x[:, :1])
    b = run(OneEuro(1, 3.0, 0.2), x[:, 1:])
    assert np.allclose(both, np.hstack([a, b]))


def test_missing_values_hold_and_unknown_channels_start_fresh() -> None:
    f = OneEuro(2, 1.0, 0.0)
    f(np.array([1.0, np.nan]), 0.0)
    out = f(np.array([np.nan, np.nan]), 1 / RATE)
    assert out[0] == 1.0 and math.isnan(out[1])
    out = f(np.array([2.0, 5.0]), 2 / RATE)
    assert 1.0 < out[0] < 2.0 and out[1] == 5.0       # the new channel starts at its value


def test_time_not_advancing_returns_the_last_estimate_and_reset_forgets() -> None:
    f = OneEuro(1, 1.0, 0.0)
    f(np.array([0.0]), 1.0)
    a = f(np.array([1.0]), 1.1)
    assert f(np.array([9.0]), 1.1)[0] == a[0]
    assert f(np.array([9.0]), 1.0)[0] == a[0]
    f.reset()
    assert f(np.array([9.0]), 2.0)[0] == 9.0


def test_time_going_back_starts_a_new_timeline() -> None:
    """A replay restarted (time back by more than BACK_S): the filter starts again at the new
    value instead of returning its old estimate until the time catches up; a step back within
    BACK_S (a late timestamp) still returns the last estimate.  Both filters alike."""
    from faced.retarget.filters import BACK_S, SmallOneEuro
    for f in (OneEuro(2, 1.0, 0.0), SmallOneEuro(2, 1.0, 0.0)):
        for i in range(60):
            f(np.array([1.0, 2.0]), i / RATE)
        last = np.asarray(f(np.array([1.0, 2.0]), 60 / RATE))
        late = np.asarray(f(np.array([9.0, 9.0]), 60 / RATE - 0.5 * BACK_S))
        assert np.array_equal(late, last)
        again = np.asarray(f(np.array([0.0, 5.0]), 0.0))
        assert again.tolist() == [0.0, 5.0]
        nxt = np.asarray(f(np.array([0.0, 5.0]), 1 / RATE))
        assert nxt.tolist() == [0.0, 5.0]                 # filtered from the new start, not the old


def test_a_replayed_clip_is_read_again_from_its_start() -> None:
    """py-feat's single_face (dlib) played to its broad smile (frame 69), then played again
    from its first frame with the time starting at 0 again (a looping file, a library caller's
    replay): its neutral first second reads no smile, as the first pass did (the old filter held
    mouthSmile* at 1.0 for the whole replayed 1.5 s)."""
    from faced.retarget.options import NeutralOptions, RetargetOptions
    from faced.retarget.pipeline import Retargeter
    from faced.retarget.types import Landmarks
    from support.data import feat_dlib
    tracked = feat_dlib("single_face.mp4")[0]
    rt = Retargeter(RetargetOptions(neutral=NeutralOptions(load_at_start=False, save_on_capture=False)))

    def play(frames: list) -> np.ndarray:
        out = []
        for k, lm in enumerate(frames):
            t = k / 30.0
            if lm is not None:
                lm = Landmarks(lm.points, lm.confidence, lm.frame_size, t)
            w = rt.update(lm, t).weights
            out.append(max(w["mouthSmileLeft"], w["mouthSmileRight"]))
        return np.array(out)

    first = play(tracked[:70])
    assert first[:15].max() <= 0.05 and first[60:].min() >= 0.9       # neutral, then her smile
    again = play(tracked[:15])
    assert again.max() <= 0.1, np.round(again, 2)


def test_bad_parameters_are_refused() -> None:
    with pytest.raises(ValueError, match="min_cutoff"):
        OneEuro(2, 0.0, 0.0)
    with pytest.raises(ValueError, match="beta"):
        OneEuro(2, 1.0, -1.0)


def test_presence_fades_in_and_out_at_the_configured_rates() -> None:
    p = Presence(min_confidence=0.3, full_confidence=0.6, fade_in=0.2, fade_out=0.5)
    vals = [p.update(0.9, i / 100) for i in range(30)]
    assert vals[0] == 0.0 and vals[10] == pytest.approx(0.5) and vals[20] == 1.0
    vals = [p.update(None, 0.3 + i / 100) for i in range(1, 60)]
    assert vals[23] == pytest.approx(0.5) and vals[48] == pytest.approx(0.0, abs=1e-9)   # from t=0.29
    # partial confidence gives a partial target; low confidence is no face
    p = Presence(0.3, 0.6, 0.0, 0.0)
    assert p.update(0.45, 0.0) == pytest.approx(0.5)
    assert p.update(0.2, 0.1) == 0.0
    assert p.update(float("nan"), 0.2) == 0.0


def test_small_filter_equals_the_vectorised_one() -> None:
    """SmallOneEuro (plain floats, for the 4 gaze angles) against OneEuro, gaps included."""
    from faced.retarget.filters import SmallOneEuro
    rng = np.random.default_rng(4)
    xs = np.cumsum(rng.normal(0, 1.0, (300, 4)), axis=0)
    xs[50:60, 1] = np.nan
    xs[:5, 3] = np.nan                                     # a channel without a first value
    a, b = OneEuro(4, 2.0, 0.05, 1.0), SmallOneEuro(4, 2.0, 0.05, 1.0)
    for i, x in enumerate(xs):
        ra, rb = a(x, i / RATE), b(x, i / RATE)
        assert np.allclose(ra, rb, equal_nan=True, rtol=1e-12, atol=1e-12), i
    b.reset()
    assert b([1.0, 2.0, 3.0, 4.0], 100.0).tolist() == [1.0, 2.0, 3.0, 4.0]
    with pytest.raises(ValueError):
        SmallOneEuro(4, 0.0)


# ---- the brows' settings, chosen by measurement (bench.fidelity --tune-filters) -------------
def _brow_inner_up(frames: list, filters) -> np.ndarray:
    from faced.retarget.options import NeutralOptions, RetargetOptions
    from faced.retarget.pipeline import Retargeter
    rt = Retargeter(RetargetOptions(neutral=NeutralOptions(load_at_start=False, save_on_capture=False),
                                    filters=filters))
    return np.array([rt.update(lm, i / 30.0).weights.get("browInnerUp", 0.0) for i, lm in enumerate(frames)])


def test_a_real_brow_raise_is_followed_without_the_old_lag(carphone_dlib) -> None:
    """carphone (a real man, 176x144, tracked by dlib) raises his brows at frames 55-58
    (MediaPipe's browInnerUp 0.18 -> 0.85 in three frames) and drops them at 62-65 (0.64 ->
    0.08).  Unfiltered, ours tops out at 1.0 on 57-58 and is back at 0 by 64.  With the brows'
    default One Euro (5 Hz / 0.3, the least lag at half the unfiltered rest jitter) the top
    reads >= 0.9 at frame 58 (measured 0.99; the hand-set 1 Hz / 0.3 read 0.73, a frame
    late) and the drop <= 0.2 at frame 65 (measured 0.10; 0.34 before)."""
    from faced.retarget.options import FilterOptions
    raw = _brow_inner_up(carphone_dlib, FilterOptions(enabled=False))
    assert raw[57:59].min() >= 0.9 and raw[64:66].max() <= 0.05, (raw[55:67].round(2))   # the move is real
    ours = _brow_inner_up(carphone_dlib, FilterOptions())
    assert ours[58] >= 0.9, ours[55:67].round(2)
    assert ours[65] <= 0.2, ours[55:67].round(2)


# ---- the head's One Euro (bench.fidelity --tune-filters, docs/fidelity.md round 15) --------
def _heads(frames: list, filters) -> np.ndarray:
    from faced.retarget.options import NeutralOptions, RetargetOptions
    from faced.retarget.pipeline import Retargeter
    rt = Retargeter(RetargetOptions(neutral=NeutralOptions(load_at_start=False, save_on_capture=False),
                                    filters=filters))
    return np.array([rt.update(lm, i / 30.0).head for i, lm in enumerate(frames)])


def test_a_still_real_head_moves_under_a_pixel_a_frame_at_an_avatars_crown(carphone_frames) -> None:
    """carphone's first frame (176x144) with fresh sensor noise each frame (sigma 3 grey
    levels), tracked by dlib: a head that does not move.  After 1 s the head's frame-to-frame
    RMS stays <= 0.25 degrees on every axis with the default head filter (1 Hz / 0.05;
    measured 0.14, pitch, on seeds 1-3), ~1 px a frame at the crown of an avatar framed
    head-and-shoulders in 1080p (bench.fidelity_head.HEAD_STILL_LIMIT; the rule's faster
    pick 1 / 0.2, not adopted, reads 0.20; 1 / 0.5 0.30 and 0.5 / 1 0.38 fail).  Unfiltered it
    is 0.87 (the filter is what holds it)."""
    from faced.devices import trackers
    from faced.retarget.options import FilterOptions
    rng = np.random.default_rng(1)
    frame = carphone_frames[0]
    tracker = trackers.create("dlib")
    try:
        frames = [tracker.track(np.clip(frame + rng.normal(0, 3.0, frame.shape), 0, 255).astype(np.uint8), i / 30)
                  for i in range(120)]
    finally:
        tracker.close()
    assert all(lm is not None for lm in frames)

    def jitter(filters) -> np.ndarray:
        return np.sqrt(np.mean(np.diff(_heads(frames, filters)[30:], axis=0) ** 2, axis=0))
    raw = jitter(FilterOptions(enabled=False))
    assert raw.max() > 0.5, raw.round(3)
    ours = jitter(FilterOptions())
    assert ours.max() <= 0.25, ours.round(3)


def test_a_mirrored_head_turns_the_other_way(carphone_dlib) -> None:
    """bench.fidelity_head scores reversed + mirrored runs against MediaPipe's pose with yaw
    and roll negated, pitch kept: faced's head on carphone (a real man turning and tilting,
    spreads of 4-6 degrees) and on the same points mirrored agree so, r >= 0.99 per axis
    (measured 1.00: the pipeline is symmetric)."""
    from faced.retarget.checks import mirror_landmarks
    from faced.retarget.options import FilterOptions
    from faced.retarget.types import Landmarks
    mirrored = [None if lm is None else Landmarks(mirror_landmarks(lm.points, int(lm.frame_size[0])), lm.confidence,
                                                  lm.frame_size, lm.t, extra=lm.extra)
                for lm in carphone_dlib]
    a = _heads(carphone_dlib, FilterOptions())[60:]
    b = _heads(mirrored, FilterOptions())[60:]
    for j, sign in enumerate((-1.0, 1.0, -1.0)):
        r = float(np.corrcoef(a[:, j], sign * b[:, j])[0, 1])
        assert r >= 0.99, (j, r)
