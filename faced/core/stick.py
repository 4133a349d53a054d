"""Analog stick to rig point: radial dead zone, response curve, absolute and latched modes.

Consumes: stick positions normalised to [-1, 1] per axis (+x right, +y up), and the time
step between updates.  Emits: a point in a rig's domain.  Pure (no clock: the caller
passes ``dt``).

* Radial dead zone with rescaling: magnitudes below ``inner`` give 0; from ``inner`` to
  ``outer`` the magnitude is rescaled to 0..1 (so there is no jump at the edge of the dead
  zone), above ``outer`` it is 1.  The direction is kept.
* Response curve: the rescaled magnitude ``m`` becomes ``m ** curve`` (1 linear; 2 gives
  finer control near the centre).
* ``absolute``: the point is ``rest + v * reach`` (``reach`` = half the domain's size), so
  it follows the stick and springs back to the rest point when the stick is released.
* ``latched``: the stick is a velocity, ``point += v * speed * dt``; the point stays where it
  is left.  Both modes clamp the point to the domain.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

__all__ = ["StickMapper", "StickShaper", "radial_dead_zone"]

Mode = Literal["absolute", "latched"]


def radial_dead_zone(x: float, y: float, inner: float, outer: float = 1.0) -> tuple[float, float]:
    """``(x, y)`` with a radial dead zone and the live range rescaled to magnitude 0..1."""
    m = math.hypot(x, y)
    if m <= inner or m == 0.0:
        return (0.0, 0.0)
    scaled = min((m - inner) / (outer - inner), 1.0)
    return (x / m * scaled, y / m * scaled)


@dataclass(frozen=True)
class StickShaper:
    """Dead zone plus response curve: raw stick -> shaped vector of magnitude 0..1."""

    inner: float = 0.12
    outer: float = 0.95
    curve: float = 1.5

    def __post_init__(self) -> None:
        if not 0.0 <= self.inner < self.outer <= 1.5:
            raise ValueError("dead zone must satisfy 0 <= inner < outer <= 1.5; "
                             f"got inner={self.inner}, outer={self.outer}")
        if not self.curve > 0.0:
            raise ValueError(f"curve must be > 0; got {self.curve}")

    def __call__(self, x: float, y: float) -> tuple[float, float]:
        dx, dy = radial_dead_zone(x, y, self.inner, self.outer)
        m = math.hypot(dx, dy)
        if m == 0.0:
            return (0.0, 0.0)
        k = m ** self.curve / m
        return (dx * k, dy * k)


class StickMapper:
    """A stick driving a point in ``bounds`` (``absolute`` or ``latched``)."""

    def __init__(self, bounds: tuple[float, float, float, float], rest: tuple[float, float],
                 shaper: StickShaper | None = None, mode: Mode = "absolute", speed: float = 1.5) -> None:
        if mode not in ("absolute", "latched"):
            raise ValueError(f"mode must be 'absolute' or 'latched'; got {mode!r}")
        self.bounds = bounds
        self.rest = rest
        self.shaper = shaper or StickShaper()
        self.mode: Mode = mode
        self.speed = speed
        self.point = self._clamp(*rest)

    def _clamp(self, x: float, y: float) -> tuple[float, float]:
        x0, y0, x1, y1 = self.bounds
        return (min(max(x, x0), x1), min(max(y, y0), y1))

    def reset(self, point: tuple[float, float] | None = None) -> tuple[float, float]:
        """Put the point at ``point`` (default: the rest point)."""
        self.point = self._clamp(*(point if point is not None else self.rest))
        return self.point

    def update(self, x: float, y: float, dt: float) -> tuple[float, float]:
        """Advance by ``dt`` seconds with the stick at ``(x, y)``; returns the new point."""
        vx, vy = self.shaper(x, y)
        x0, y0, x1, y1 = self.bounds
        if self.mode == "absolute":
            rx, ry = (x1 - x0) / 2.0, (y1 - y0) / 2.0
            self.point = self._clamp(self.rest[0] + vx * rx, self.rest[1] + vy * ry)
        else:
            step = self.speed * max(dt, 0.0)
            self.point = self._clamp(self.point[0] + vx * step, self.point[1] + vy * step)
        return self.point
