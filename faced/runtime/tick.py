"""One tick: the newest sample of every source -> fusion -> one frame to every sink.

Consumes the source and sink maps and the tick time; emits a :class:`FusedFrame` (also
kept as ``last_frame``) with its ``capture_mono``: the capture time of the newest fresh
sample it carries, so a subscriber can tell capture -> publish delay.  ``seq`` rises by
one per frame; ``t`` (wall clock) never goes backwards.

A malformed sample (non-finite values on its channels, the wrong length) is dropped and
counted, and its source shows ``error`` with the reason until a good sample comes (its
layer fades out meanwhile); every other source and every sink goes on.  Sinks
drop and count on their own; a sink that raises is counted and kept.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from faced import channels
from faced.core.frame import FusedFrame, Sample
from faced.core.fusion import Fusion
from faced.runtime.stats import Counters, Rolling

log = logging.getLogger("faced.tick")

_SHAPE = (channels.N_CHANNELS,)


class Ticker:
    def __init__(self, fusion: Fusion, counters: Counters, wallclock: Callable[[], float],
                 stats_n: int = 3600) -> None:
        self.fusion = fusion
        self.counters = counters
        self.wallclock = wallclock
        self.seq = 0
        self.last_frame: FusedFrame | None = None
        self._last_t = 0.0
        self._seen: dict[str, float] = {}
        self._bad: set[str] = set()
        #: per source: the (values, mask) arrays of its last sample that passed the check
        #: (a sample's arrays are not changed once made, so the same arrays pass again)
        self._good: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self._stats_n = stats_n
        #: per source: capture -> publish delay of each fresh sample, seconds
        self.delays: dict[str, Rolling] = {}

    def _checked(self, src: Any, sample: Sample | None) -> Sample | None:
        if sample is None:
            return None
        v, m = sample.values, sample.mask
        name = src.name
        good = self._good.get(name)
        if good is not None and good[0] is v and good[1] is m and math.isfinite(sample.t) \
                and math.isfinite(sample.confidence):
            return sample
        ok = (isinstance(v, np.ndarray) and v.shape == _SHAPE and isinstance(m, np.ndarray) and m.shape == _SHAPE
              and math.isfinite(sample.t) and math.isfinite(sample.confidence))
        # one sum is finite exactly when every value is (weights and angles are far from
        # overflow); only otherwise is the slower check made
        if ok and not math.isfinite(v.sum()):
            if np.isfinite(v[m]).all():
                # garbage outside the sample's own channels: cleared, so it cannot leak
                sample = Sample(np.where(m, v, 0.0), m, sample.t, sample.confidence, sample.extra)
            else:
                ok = False
        if not ok:
            self._good.pop(name, None)
            self.counters.count("engine", "bad_samples")
            if name not in self._bad:
                self._bad.add(name)
                src.bad_sample("a sample with non-finite values (NaN or infinity) or the wrong shape; dropped")
            return None
        if name in self._bad:
            self._bad.discard(name)
            src.good_sample()
        if sample.values is v:      # (not a cleared copy)
            self._good[name] = (v, m)
        return sample

    def step(self, now: float, sources: Mapping[str, Any], sinks: Mapping[str, Any]) -> FusedFrame:
        samples: dict[str, Sample | None] = {}
        capture: float | None = None
        seen, checked, good_arrays, isfinite = self._seen, self._checked, self._good, math.isfinite
        extra: dict[str, Any] = {}
        for name, src in sources.items():
            if not src.started:
                continue
            s = src.sample(now)
            if s is None:
                samples[name] = None
                continue
            good = good_arrays.get(name)
            if good is None or good[0] is not s.values or good[1] is not s.mask or not isfinite(s.t) \
                    or not isfinite(s.confidence):
                s = checked(src, s)         # (the arrays that passed last time need no check)
                samples[name] = s
                if s is None:
                    continue
            else:
                samples[name] = s
            if s.extra:
                extra[name] = s.extra
            t = s.t
            if t == now:
                # computed at the tick (idle, constant): no capture to time
                seen[name] = t
            elif seen.get(name) != t:
                # a sample this engine has not published yet: its capture -> publish delay
                seen[name] = t
                if t < now:  # pushed from a capture (computed samples carry t == now)
                    d = self.delays.get(name)
                    if d is None:
                        d = self.delays[name] = Rolling(self._stats_n)
                    d.add(now - t)
                    if capture is None or t > capture:
                        capture = t
        result = self.fusion.step(now, samples)
        if extra:   # only the layers that show
            alphas = result.alphas
            extra = {n: e for n, e in extra.items() if alphas.get(n, 0.0) > 0.0}
        self.seq += 1
        t = self.wallclock()
        if t < self._last_t:  # the wall clock was set back: keep t monotonic for receivers
            t = self._last_t
        self._last_t = t
        frame = FusedFrame(self.seq, t, now, result.values, result.covered, result.drivers, result.alphas,
                           extra, capture_mono=capture)
        self.last_frame = frame
        for sink in sinks.values():
            try:
                sink.send(frame)
            except Exception as err:  # noqa: BLE001 - one sink's bug must not stop the others
                self.counters.count("engine", "sink_errors")
                log.error("sink %s: send failed: %s: %s", getattr(sink, "name", "?"), type(err).__name__, err)
        return frame

    def forget(self, name: str) -> None:
        self._seen.pop(name, None)
        self._good.pop(name, None)
        self.delays.pop(name, None)


__all__ = ["Ticker"]
