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
