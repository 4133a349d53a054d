"""One tick: the newest sample of every source -> fusion -> one frame to every sink.

Consumes the source and sink maps and the tick time; emits a :class:`FusedFrame` (also
kept as ``last_frame``) with its ``capture_mono``: the capture time of the newest fresh
sample it carries, so a subscriber can tell capture -> publish delay.  ``seq`` rises by
one per frame; ``t`` (wall clock) never goes backwards.

A source whose sample is malformed (non-finite values, wrong length) is faulted (it goes
to ``error`` and its layer fades out); every other source and every sink goes on.  Sinks
drop and count on their own; a sink that raises is counted and kept.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from faced import channels
from faced.core.frame import FusedFrame, Sample
from faced.core.fusion import Fusion
from faced.runtime.stats import Counters, Rolling

log = logging.getLogger("faced.tick")

_N = channels.N_CHANNELS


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
        self._stats_n = stats_n
        #: per source: capture -> publish delay of each fresh sample, seconds
        self.delays: dict[str, Rolling] = {}

    def _checked(self, src: Any, sample: Sample | None) -> Sample | None:
        if sample is None:
            return None
        v = sample.values
        if (not isinstance(v, np.ndarray) or v.shape != (_N,) or sample.mask.shape != (_N,)
                or not np.isfinite(v[sample.mask]).all() or not np.isfinite(sample.t)
                or not np.isfinite(sample.confidence)):
            src.fault("sample", ValueError("a sample with non-finite values or the wrong shape"))
            self.counters.count("engine", "bad_samples")
            return None
        return sample

    def step(self, now: float, sources: Mapping[str, Any], sinks: Mapping[str, Any]) -> FusedFrame:
        samples: dict[str, Sample | None] = {}
        capture: float | None = None
        for name, src in sources.items():
            if not src.started:
                continue
            s = self._checked(src, src.sample(now))
            samples[name] = s
            if s is not None and self._seen.get(name) != s.t:
                # a sample this engine has not published yet: its capture -> publish delay
                self._seen[name] = s.t
                if s.t < now:  # pushed from a capture (computed samples carry t == now)
                    d = self.delays.get(name)
                    if d is None:
                        d = self.delays[name] = Rolling(self._stats_n)
                    d.add(now - s.t)
                    if capture is None or s.t > capture:
                        capture = s.t
        result = self.fusion.step(now, samples)
        extra = {n: s.extra for n, s in samples.items() if s is not None and s.extra
                 and result.alphas.get(n, 0.0) > 0.0}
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
        self.delays.pop(name, None)


__all__ = ["Ticker"]
