"""The ``idle`` source: automatic blinks, breathing and head sway (no device).

Consumes tick times; emits eyeBlinkLeft/Right and head yaw/pitch/roll.  By default it is
an additive layer, so it adds life on top of the rig and is overridden by the webcam.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from faced import channels
from faced.core.frame import Sample
from faced.core.idle import IdleAnimator, IdleParams
from faced.schema import opt
from faced.sources.base import Source


@dataclass(frozen=True)
class IdleOptions:
    blink: bool = opt(True, "automatic blinks at natural random intervals")
    blink_interval_median_s: float = opt(3.5, "median time between blinks", min=0.5, max=60.0)
    blink_interval_sigma: float = opt(0.5, "log-normal spread of blink intervals", min=0.0, max=2.0)
    blink_interval_min_s: float = opt(0.8, "shortest time between blinks", min=0.1, max=60.0)
    blink_duration_s: float = opt(0.25, "duration of one blink (close + open)", min=0.05, max=2.0)
    double_blink_prob: float = opt(0.1, "probability that a blink is followed by a second one", min=0.0, max=1.0)
    breathing: bool = opt(True, "slow breathing motion on head pitch")
    breathing_hz: float = opt(0.25, "breaths per second", min=0.01, max=2.0)
    breathing_deg: float = opt(0.6, "breathing amplitude in degrees", min=0.0, max=10.0)
    sway: bool = opt(True, "slight smooth head sway")
    sway_deg: float = opt(1.0, "sway amplitude in degrees", min=0.0, max=15.0)
    seed: int = opt(-1, "random seed; -1 picks one at start", min=-1, max=2**31 - 1)


_BLINK = [channels.INDEX["eyeBlinkLeft"], channels.INDEX["eyeBlinkRight"]]
_HEAD = [channels.INDEX[n] for n in channels.HEAD_NAMES]
_BL, _BR = _BLINK
_HY = _HEAD[0]


class IdleSource(Source):
    kind = "idle"
    Options = IdleOptions
    LAYER_DEFAULTS = {"priority": 0, "mode": "additive", "mask": ["eyes", "head"],
                      "fade_ms": 300.0, "stale_ms": 1000.0}

    def _open(self) -> None:
        o: IdleOptions = self.options
        self._anim = IdleAnimator(IdleParams(
            blink=o.blink, interval_median_s=o.blink_interval_median_s,
            interval_sigma=o.blink_interval_sigma, interval_min_s=o.blink_interval_min_s,
            duration_s=o.blink_duration_s, double_prob=o.double_blink_prob,
            breathing=o.breathing, breathing_hz=o.breathing_hz, breathing_deg=o.breathing_deg,
            sway=o.sway, sway_deg=o.sway_deg, seed=None if o.seed < 0 else o.seed,
        ), t0=self.context.clock())
        self._mask = np.zeros(channels.N_CHANNELS, dtype=bool)
        if o.blink:
            self._mask[_BLINK] = True
        if o.breathing or o.sway:
            self._mask[_HEAD] = True

    def _sample_at(self, now: float) -> Sample | None:
        blink, yaw, pitch, roll = self._anim.at(now)
        values = np.zeros(channels.N_CHANNELS)
        values[_BL] = blink
        values[_BR] = blink
        values[_HY] = yaw
        values[_HY + 1] = pitch
        values[_HY + 2] = roll
        return Sample(values, self._mask, now, 1.0)

    def _health(self) -> dict:
        anim = getattr(self, "_anim", None)
        return {"blinks": anim.blinks if anim else 0}


SOURCE = IdleSource


__all__ = ["IdleOptions", "IdleSource", "SOURCE"]
