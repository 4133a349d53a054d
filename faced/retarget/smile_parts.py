"""The two smile corners' dead zone read as a shared and a one-sided part.

The corners' smile states (AU12L/R, in weight units: D_max = 1) jitter together: on still and
talking frames their frame-to-frame changes correlate (rho 0.3-0.7 on the bench's clips,
docs/fidelity.md round 31), so their shared part, the mean (L + R) / 2, jitters at 0.8-0.9 of a
corner's sigma and their one-sided part, (L - R) / 2, at 0.5-0.6 of it.  The noise floor
(:class:`faced.retarget.noise.NoiseFloor`) measures both parts' jitter as it measures every
measure's; :func:`read` gives each part its own dead zone (k times its own sigma) and reads the
corners back as shared + one-sided and shared - one-sided:

* the shared part less its zone is scaled by ``1 / (1 + z - z_shared)`` (z: the corners' mean
  zone), so a full smile reads 1 where the corners' own readings reach 1: only a weak two-sided
  smile reads more, a broad one reads as before;
* the one-sided part's zone fades out as the shared part rises (whole at 0, none from
  :data:`FADE`): a weak laugh's corners read their common rise (the weaker corner is no longer lost
  in its own zone), a broad smile keeps its measured asymmetry;
* the stronger corner reads at least its own reading, so a one-sided smile reads as before, its
  other corner 0.

:class:`Hold` weighs that reading in over the first :data:`HOLD` seconds the shared part stays
above its zone (a sustained small signal is a smile; a brief two-sided rise, the upper lip lifted
while talking, reads corner by corner as before) and starts it again when the shared part falls
by more than :data:`FALL` of its zone in one frame (the smile's end).  Pure module.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["FADE", "HOLD", "GAP", "read", "Hold", "apply"]

#: the shared part (weight units, after its zone) at which the one-sided part's zone is gone
FADE = 0.5
#: seconds the shared part is held above its zone before its reading is whole
HOLD = 0.5
#: a pause between frames longer than this (seconds) starts the hold again
GAP = 0.25
#: a fall of the shared part (raw) from one frame to the next by more than this share of its
#: zone (2.5 of its jitter's sigma) is the smile ending: the hold starts again, the corners read
#: their own (a laugh's fall kept the weaker corner lifted one frame more, through One Euro's lag)
FALL = 0.625


def read(rl: float, rr: float, dl: float, dr: float, z_mid: float, z_side: float,
         z: float) -> tuple[float, float, bool]:
    """(left, right, shared part above its zone): the corners read through the parts' zones
    (the corners' own readings while the shared part is within its zone).

    ``rl``, ``rr``: the raw smile states (weight units, before any zone); ``dl``, ``dr``: the
    corners' own readings (raw less their own zones, in [0, 1]); ``z_mid``, ``z_side``: the
    parts' zones; ``z``: the corners' mean zone (all in weight units)."""
    mid = 0.5 * (rl + rr) - z_mid
    if not mid > 0.0:
        return dl, dr, False
    mid /= 1.0 + max(z - z_mid, 0.0)
    zs = z_side * min(max(1.0 - mid / FADE, 0.0), 1.0)
    side = 0.5 * (rl - rr)
    side = math.copysign(max(abs(side) - zs, 0.0), side)
    lw, rw = min(max(mid + side, 0.0), 1.0), min(max(mid - side, 0.0), 1.0)
    if rl >= rr:
        lw = max(lw, dl)
    else:
        rw = max(rw, dr)
    return lw, rw, True


class Hold:
    """How much of :func:`read`'s reading is used, in [0, 1]: the time the shared part has been
    above its zone over :data:`HOLD` (0 while it is not; 1 without a time).  ``mid``: the shared
    part's raw value this frame, ``fall``: its zone (weight units).  Frames with the shared part
    within its zone and no hold under way need not be weighed (AUComputer skips them)."""

    def __init__(self) -> None:
        self._since: float | None = None
        self._last: float | None = None
        self._mid = 0.0

    @property
    def active(self) -> bool:
        """The shared part was above its zone on the last frame weighed (a hold under way)."""
        return self._since is not None

    def weight(self, t: float | None, on: bool, mid: float = 0.0, fall: float = math.inf) -> float:
        if t is None:
            return 1.0
        if self._last is not None and not 0.0 <= t - self._last <= GAP:
            self._since = None                  # a pause or a jump back: the hold starts again
        if self._mid - mid > fall * FALL:
            self._since = None                  # the smile ending
        self._last, self._mid = t, mid
        if not on:
            self._since = None
            return 0.0
        if self._since is None:
            self._since = t
        return min((t - self._since) / HOLD, 1.0)


def apply(d: np.ndarray, raw: np.ndarray, idx: tuple[int, int], zones: tuple[float, float, float],
          hold: Hold, t: float | None, stretch: float) -> None:
    """AUComputer's step: the corners' readings ``d[idx]`` (raw less their own zones, in [0, 1])
    moved toward :func:`read`'s by ``hold``'s weight, none of the way on a stretch's frames
    (``stretch`` in [0, 1]: the stretch's share, taken off the smile states corner by corner).
    ``zones``: the shared and one-sided parts' and the corners' mean zone (weight units)."""
    il, ir = idx
    rl, rr = raw.item(il), raw.item(ir)
    z_mid = zones[0]
    h = hold.weight(t, 0.5 * (rl + rr) > z_mid, 0.5 * (rl + rr), z_mid)
    if h <= 0.0 or stretch >= 1.0:
        return
    dl, dr = d.item(il), d.item(ir)
    lw, rw, _ = read(rl, rr, dl, dr, z_mid, zones[1], zones[2])
    h *= 1.0 - stretch
    d[il], d[ir] = dl + h * (lw - dl), dr + h * (rw - dr)
