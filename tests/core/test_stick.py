"""Stick shaping and the two stick modes (pure code)."""

from __future__ import annotations

import math

import pytest

from faced.core.stick import StickMapper, StickShaper, radial_dead_zone


def test_radial_dead_zone_rescales_without_a_jump():
    assert radial_dead_zone(0.05, 0.05, 0.1) == (0.0, 0.0)
    x, y = radial_dead_zone(0.1001, 0.0, 0.1)
    assert 0 < x < 1e-3 and y == 0.0
    x, y = radial_dead_zone(0.0, -0.55, 0.1, 1.0)
    assert x == 0.0 and y == pytest.approx(-0.5)
    x, y = radial_dead_zone(1.0, 1.0, 0.1, 0.9)    # beyond outer: magnitude 1, direction kept
    assert math.hypot(x, y) == pytest.approx(1.0) and x == pytest.approx(y)


def test_response_curve_keeps_direction_and_ends():
    lin = StickShaper(inner=0.0, outer=1.0, curve=1.0)
    sq = StickShaper(inner=0.0, outer=1.0, curve=2.0)
    assert lin(0.5, 0.0) == pytest.approx((0.5, 0.0))
    assert sq(0.5, 0.0) == pytest.approx((0.25, 0.0))
    assert sq(0.0, 1.0) == pytest.approx((0.0, 1.0))
    x, y = sq(0.3, 0.4)
    assert math.atan2(y, x) == pytest.approx(math.atan2(0.4, 0.3))
    with pytest.raises(ValueError, match="inner"):
        StickShaper(inner=0.5, outer=0.4)


def test_absolute_mode_follows_and_springs_back():
    m = StickMapper((-1, -1, 1, 1), (0.0, 0.0), StickShaper(0.1, 1.0, 1.0), mode="absolute")
    assert m.update(1.0, 0.0, 0.01) == pytest.approx((1.0, 0.0))
    assert m.update(0.0, 0.55, 0.01) == pytest.approx((0.0, 0.5))
    assert m.update(0.02, -0.03, 0.01) == (0.0, 0.0)  # released: back to rest


def test_absolute_mode_reaches_around_a_non_centred_rest_and_clamps():
    m = StickMapper((0, 0, 2, 4), (0.5, 1.0), StickShaper(0.0, 1.0, 1.0), mode="absolute")
    assert m.update(1.0, 0.0, 0.0) == pytest.approx((1.5, 1.0))
    assert m.update(-1.0, -1.0, 0.0) == pytest.approx((0.0, 0.0))  # clamped at the edge


def test_latched_mode_integrates_and_stays():
    m = StickMapper((-1, -1, 1, 1), (0.0, 0.0), StickShaper(0.1, 1.0, 1.0), mode="latched", speed=2.0)
    for _ in range(10):
        m.update(1.0, 0.0, 0.01)
    assert m.point == pytest.approx((0.2, 0.0))
    m.update(0.0, 0.0, 0.5)
    assert m.point == pytest.approx((0.2, 0.0))   # stays where it was left
    for _ in range(200):
        m.update(0.0, 1.0, 0.05)
    assert m.point == pytest.approx((0.2, 1.0))   # clamped to the domain
    assert m.reset() == (0.0, 0.0)
