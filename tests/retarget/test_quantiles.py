"""The rest window's quantiles (faced/retarget/quantiles.py)."""

from __future__ import annotations

import numpy as np
import pytest

from faced.retarget.quantiles import frame_weighted, nearest_rank


@pytest.mark.parametrize("n", [1, 2, 3, 10, 151, 600])
def test_equal_frames_give_the_nearest_rank(n: int) -> None:
    """With every sample one frame (or every one three) both are sorted(v)[int(q (n - 1) + 0.5)],
    the rank the window uses for every other AU; ties included (values on a coarse grid)."""
    rng = np.random.default_rng(n)
    for _ in range(20):
        v = np.round(rng.normal(0, 1, n), 1)
        for q in (0.0, 0.1, 0.15, 0.2, 0.35, 0.5, 0.8, 0.9, 1.0):
            want = np.sort(v)[min(int(q * (n - 1) + 0.5), n - 1)]
            assert frame_weighted(v[:, None], np.ones(n), np.array([q]))[0] == want, (n, q)
            assert frame_weighted(v[:, None], np.full(n, 3.0), np.array([q]))[0] == want, (n, q)
            assert nearest_rank(v, q) == want, (n, q)


def test_a_sample_weighs_the_frames_it_stands_for() -> None:
    """150 samples of one frame each at 0 (the dense start, 150 frames), then 60 of three
    frames each at 1 (180 frames): most of the time was at 1, so the median is 1, though
    most samples are 0s; the 0.4 quantile (frame 132 of 330) is still 0.  Negated, the 1s come first
    (180 frames): the median is -1."""
    v = np.r_[np.zeros(150), np.ones(60)]
    frames = np.r_[np.ones(150), np.full(60, 3.0)]
    assert np.median(v) == 0.0
    two = np.stack([v, -v], axis=1)                                # each column its own order and quantile
    assert frame_weighted(two, frames, np.array([0.5, 0.5])).tolist() == [1.0, -1.0]
    assert frame_weighted(two, frames, np.array([0.4, 0.5])).tolist() == [0.0, -1.0]
    order = np.random.default_rng(1).permutation(len(v))          # the ring's order does not matter
    assert frame_weighted(two[order], frames[order], np.array([0.5, 0.4])).tolist() == [1.0, -1.0]


def test_nearest_rank_takes_each_column() -> None:
    v = np.array([[3.0, 10.0], [1.0, 30.0], [2.0, 20.0]])
    assert nearest_rank(v, 0.5).tolist() == [2.0, 20.0]
    assert nearest_rank(v, 1.0).tolist() == [3.0, 30.0]


def _reference(col: np.ndarray, frames: np.ndarray, q: float) -> float:
    """frame_weighted's definition, one column, in plain Python: the samples in order of value
    (NaN last), equal values by row; each at the middle of its frames; the one whose middle is
    nearest to the q point between the first middle and the last (a tie: the later one)."""
    n = len(col)
    order = sorted(range(n), key=lambda i: (col[i] != col[i], 0.0 if col[i] != col[i] else col[i], i))
    mids, total = [], 0.0
    for i in order:
        total += frames[i]
        mids.append(total - 0.5 * frames[i])
    t = q * (mids[-1] - mids[0]) + mids[0]
    k = next((j for j, m in enumerate(mids) if m >= t), n)
    if k == n or (k > 0 and t - mids[k - 1] < mids[k] - t):
        k -= 1
    return float(col[order[k]])


def test_frame_weighted_is_its_definition_on_every_kind_of_window() -> None:
    """Against the plain definition (_reference) on random windows: values on a coarse grid (ties
    between a one-frame and a three-frame sample, where the order by row decides), NaN, -0.0 and
    +-inf, the ring's wrap (new three-frame samples, then the one-frame start, then old ones), mixed
    frames, q at 0 and 1: the same value to the last bit (the sort behind it changed, review 4)."""
    rng = np.random.default_rng(26)
    for trial in range(300):
        n = int(rng.integers(1, 260))
        v = rng.normal(0, 1, (n, 3))
        if trial % 2:
            v = np.round(v, 1)
        if trial % 5 == 0:
            v[rng.random((n, 3)) < 0.1] = np.nan
        if trial % 7 == 0:
            v[rng.random((n, 3)) < 0.2] = -0.0
            v[rng.random((n, 3)) < 0.05] = np.inf
            v[rng.random((n, 3)) < 0.05] = -np.inf
        frames = np.full(n, 3.0)
        a, b = sorted(rng.integers(0, n + 1, 2))
        frames[a:b] = 1.0
        if trial % 11 == 0:
            frames = rng.integers(1, 5, n).astype(float)
        q = rng.choice([0.0, 0.2, 0.5, 0.6, 0.9, 1.0], 3) if trial % 3 else rng.random(3)
        got = frame_weighted(v, frames, q)
        for j in range(3):
            want = _reference(v[:, j], frames, float(q[j]))
            assert np.array_equal(got[j], want, equal_nan=True) and np.signbit(got[j]) == np.signbit(want), \
                (trial, j, got[j], want)


def test_one_kind_of_sample_takes_the_rank_from_the_sorted_window_at_every_size() -> None:
    """Once the window holds one kind of sample only (the start's one-frame samples have left the
    ring: the daemon's steady state), AdaptiveRest passes its sorted window and frame_weighted
    takes the rank from it with no sort: the same value as the sort's for every window size up to
    1200, every rest quantile of the table, 1 and 3 frames a sample, ties included (review 4).
    That rank is the nearest rank, (q (n - 1) + 0.5).astype(int), but for float rounding at a half
    rank (n = 91, q = 0.35 is rank 32, the nearest rank 31): why it is not taken from there."""
    from faced.retarget import action_units as au
    qs = np.unique(au.SPEC_REST_Q)
    rng = np.random.default_rng(9)
    for n in range(1, 1201):
        v = np.round(rng.normal(0, 1, (n, len(qs))), 1)
        for every in (1.0, 3.0):
            frames = np.full(n, every)
            assert frame_weighted(v, frames, qs, np.sort(v, axis=0)).tolist() == frame_weighted(v, frames, qs).tolist()
    v = np.arange(91.0)[:, None]
    assert frame_weighted(v, np.full(91, 3.0), np.array([0.35])).tolist() == [32.0]
    assert int(0.35 * 90 + 0.5) == 31
