"""Smoothing: a vectorised One Euro filter and the face presence fade.

:class:`OneEuro` (Casiez, Roussel, Vogel, CHI 2012) consumes a vector of channel values
and its timestamp per call and emits the filtered vector.  Every channel has its own
``min_cutoff``, ``beta`` and ``d_cutoff`` (arrays prepared at construction), so one call
filters AUs, head angles and gaze with per-region parameters:

    alpha(fc, dt) = 1 / (1 + tau / dt),  tau = 1 / (2 pi fc)
    dx   = (x - x_prev) / dt;      dx_hat = dx_hat_prev + alpha(d_cutoff) (dx - dx_hat_prev)
    fc   = min_cutoff + beta |dx_hat|
    x_hat = x_hat_prev + alpha(fc) (x - x_hat_prev)

:class:`Presence` turns per-frame tracker confidence into a source strength in [0, 1]
that rises and falls at bounded rates (the lost-face fade).  Pure module: numpy only.
"""

from __future__ import annotations

import math

import numpy as np

from faced.retarget import _kernel

__all__ = ["OneEuro", "SmallOneEuro", "Presence", "BACK_S"]

#: Time stepping back by more than this (seconds) starts the filter again at the new value: a
#: replay restarted or media time looping.  Without it the filter returned its last estimate
#: until the time caught up (a smile held for the whole replayed stretch).  A smaller step back
#: (a late or duplicate timestamp) keeps returning the last estimate.
BACK_S = 0.25


class OneEuro:
    """Vectorised One Euro filter over ``n`` channels.

    ``min_cutoff``, ``beta``, ``d_cutoff``: scalars or (n,) arrays.  ``__call__(x, t)``
    with ``x`` (n,) and ``t`` seconds returns the filtered (n,) array: a new array each
    call, which is also the filter's state (read it, do not modify it).
    Non-finite inputs keep that channel's previous estimate (NaN until a first value).  A call with a time not
    after the previous one returns the previous estimate unchanged.  ``reset()`` forgets
    the state (the next sample passes through unfiltered).
    """

    def __init__(self, n: int, min_cutoff: float | np.ndarray = 1.0, beta: float | np.ndarray = 0.0,
                 d_cutoff: float | np.ndarray = 1.0, kernel: bool = True) -> None:
        self.n = n
        self.min_cutoff = np.broadcast_to(np.asarray(min_cutoff, dtype=float), (n,)).copy()
        self.beta = np.broadcast_to(np.asarray(beta, dtype=float), (n,)).copy()
        d_cutoff = np.broadcast_to(np.asarray(d_cutoff, dtype=float), (n,))
        if (self.min_cutoff <= 0).any() or (d_cutoff <= 0).any() or (self.beta < 0).any():
            raise ValueError("OneEuro: min_cutoff and d_cutoff must be > 0 and beta >= 0")
        tau_d = 1.0 / (2.0 * math.pi * d_cutoff)
        # one d_cutoff for all channels (the usual case): the speed smoothing is a scalar
        self._tau_d: float | np.ndarray = float(tau_d[0]) if (tau_d == tau_d[0]).all() else tau_d
        self._tau_min = 1.0 / (2.0 * math.pi)
        self._x: np.ndarray | None = None
        self._finite = False
        self._dx = np.zeros(n)
        self._t = 0.0
        # the C kernel (faced.retarget._kernel) for finite input: the same arithmetic per
        # element, on the state in _kx (the last returned array is a copy of it)
        self._kern = _kernel.kernels() if kernel else None
        if self._kern is not None:
            self._kin = np.zeros(n)
            self._kx = np.zeros(n)
            self._kowner: np.ndarray | None = None     # the returned array _kx holds
            tau = np.ascontiguousarray(np.broadcast_to(np.asarray(self._tau_d, dtype=float), (n,)))
            self._ktau = tau
            self._ksc = np.array([self._tau_min, 1.0])      # tau_min, dt
            self._kblock = _kernel.Block(n, self._kin, self._kx, self._dx, self.beta, self.min_cutoff, tau,
                                         n if isinstance(self._tau_d, np.ndarray) else 1, self._ksc)

    @property
    def kernel(self) -> bool:
        """True when finite input is filtered in the C kernel."""
        return self._kern is not None

    def reset(self) -> None:
        self._x = None
        self._dx[:] = 0.0

    def __call__(self, x: np.ndarray, t: float, finite: bool = False) -> np.ndarray:
        """Filter ``x`` at time ``t``; ``finite=True`` promises ``x`` has no NaN/inf
        (skips that check)."""
        x = np.asarray(x, dtype=float)
        if self._x is not None and t < self._t - BACK_S:   # time went back: a new timeline (a replay
            self.reset()                                  # restarted), not an old estimate held
        if self._x is None:
            self._x = x.copy()
            self._t = t
            self._finite = bool(np.isfinite(x).all())
            return x.copy()
        dt = t - self._t
        if not dt > 0:                            # the same time again (or NaN): the last output
            return self._x.copy()
        self._t = t
        prev = self._x
        good = finite or bool(np.isfinite(x).all())
        if self._kern is not None and good and self._finite:
            if prev is not self._kowner:
                np.copyto(self._kx, prev)
            np.copyto(self._kin, x)
            self._ksc[1] = dt
            self._kern.one_euro(self._kblock.ptr)
            out = self._x = self._kowner = self._kx.copy()
            return out
        if not (good and self._finite):
            ok = np.isfinite(x)
            fresh = ok & ~np.isfinite(prev)        # a channel that had no value yet
            x = np.where(ok, x, prev)              # a missing value keeps the estimate
            prev = np.where(fresh, x, prev)
            diff = np.nan_to_num(x - prev)
        else:
            diff = x - prev
        tau_d = self._tau_d
        a_d = 1.0 / (1.0 + tau_d / dt)        # a float when all d_cutoff are equal
        dx_hat = self._dx                     # dx_hat + a_d (diff / dt - dx_hat)
        dx_hat *= 1.0 - a_d
        dx_hat += diff * (a_d / dt)
        c = np.abs(dx_hat)                    # fc = min_cutoff + beta |dx_hat|
        c *= self.beta
        c += self.min_cutoff
        a = c / (c + self._tau_min / dt)      # = 1 / (1 + tau / dt), tau = 1 / (2 pi fc)
        a *= diff
        a += prev
        self._x = a
        if not (good and self._finite):
            self._finite = bool(np.isfinite(a).all())
        return a


class SmallOneEuro:
    """:class:`OneEuro` for a handful of channels (gaze: 4) in plain Python floats: the
    same results (tests compare them) without numpy's per-call cost on tiny arrays."""

    def __init__(self, n: int, min_cutoff: float = 1.0, beta: float = 0.0, d_cutoff: float = 1.0) -> None:
        if min_cutoff <= 0 or d_cutoff <= 0 or beta < 0:
            raise ValueError("OneEuro: min_cutoff and d_cutoff must be > 0 and beta >= 0")
        self.n = n
        self.min_cutoff, self.beta = float(min_cutoff), float(beta)
        self._tau_d = 1.0 / (2.0 * math.pi * d_cutoff)
        self._tau_min = 1.0 / (2.0 * math.pi)
        self._x: list[float] | None = None
        self._dx = [0.0] * n
        self._t = 0.0

    def reset(self) -> None:
        self._x = None
        self._dx = [0.0] * self.n

    def __call__(self, x, t: float) -> np.ndarray:  # any sequence of n floats
        xs = [float(v) for v in x]
        if self._x is not None and t < self._t - BACK_S:   # a new timeline, as OneEuro's
            self.reset()
        if self._x is None:
            self._x, self._t = xs, t
            return np.array(xs)
        dt = t - self._t
        if not dt > 0:
            return np.array(self._x)
        self._t = t
        a_d = 1.0 / (1.0 + self._tau_d / dt)
        out = []
        for i, (v, prev) in enumerate(zip(xs, self._x)):
            if not math.isfinite(v):
                v = prev                            # a missing value keeps the estimate
            elif not math.isfinite(prev):
                prev = v                            # a channel that had no value yet
            diff = v - prev if math.isfinite(v) else 0.0
            dxh = self._dx[i] + a_d * (diff / dt - self._dx[i])
            self._dx[i] = dxh
            c = (self.min_cutoff + self.beta * abs(dxh)) * dt
            out.append(prev + c / (c + self._tau_min) * diff)
        self._x = out
        return np.array(out)


class Presence:
    """Tracker confidence -> source strength in [0, 1] with bounded fade rates.

    The target strength is 0 without a face or below ``min_confidence``, 1 at or above
    ``full_confidence`` and linear in between; the strength moves toward it by at most
    ``dt / fade_in`` per update when rising and ``dt / fade_out`` when falling (seconds;
    0 means instant).
    """

    def __init__(self, min_confidence: float = 0.3, full_confidence: float = 0.6,
                 fade_in: float = 0.15, fade_out: float = 0.3) -> None:
        self.min_confidence = min_confidence
        self.full_confidence = max(full_confidence, min_confidence + 1e-6)
        self.fade_in = fade_in
        self.fade_out = fade_out
        self.value = 0.0
        self._t: float | None = None

    def target(self, confidence: float | None) -> float:
        if confidence is None or not math.isfinite(confidence) or confidence < self.min_confidence:
            return 0.0
        return min(1.0, (confidence - self.min_confidence) / (self.full_confidence - self.min_confidence))

    def update(self, confidence: float | None, t: float) -> float:
        goal = self.target(confidence)
        dt = 0.0 if self._t is None else max(0.0, t - self._t)
        self._t = t
        if goal >= self.value:
            step = math.inf if self.fade_in <= 0 else dt / self.fade_in
            self.value = min(goal, self.value + step)
        else:
            step = math.inf if self.fade_out <= 0 else dt / self.fade_out
            self.value = max(goal, self.value - step)
        return self.value
