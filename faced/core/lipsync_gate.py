"""The lip-sync voice-activity gate: signal level with hysteresis and a tracked noise floor.

Pure module (stdlib only).  Consumes one level (dBFS) per analysis; emits whether voice
is present.  Used by :class:`faced.core.lipsync.LipsyncAnalyser`.
"""

from __future__ import annotations

import collections
from dataclasses import dataclass

from faced.errors import ConfigError
from faced.schema import opt

__all__ = ["GateParams", "SpeechLikeness", "VoiceGate"]


@dataclass(frozen=True)
class GateParams:
    """Voice-activity gate: level (RMS of the DC-free window, dBFS) with hysteresis.

    The gate opens when the level has stayed above ``open_db`` (and ``margin_db`` above
    the tracked noise floor) for ``attack_ms``; it closes when the level has stayed
    below ``close_db`` (or within ``margin_db - 3`` of the floor) for ``hold_ms``.  The
    noise floor starts at ``open_db - margin_db``, follows the level down at once (not
    below -120 dBFS) and up by at most ``floor_rise_db_s``.
    """

    open_db: float = opt(-45.0, "level that opens the gate (dBFS)", min=-120.0, max=0.0)
    close_db: float = opt(-52.0, "level below which the gate closes after hold_ms (dBFS)",
                          min=-120.0, max=0.0)
    attack_ms: float = opt(20.0, "time above the open level before the gate opens", min=0.0, max=2000.0)
    hold_ms: float = opt(300.0, "time below the close level before the gate closes", min=0.0, max=10000.0)
    margin_db: float = opt(12.0, "how far above the tracked noise floor speech must be; 0 = no floor "
                           "tracking", min=0.0, max=60.0)
    floor_rise_db_s: float = opt(1.5, "how fast the noise floor estimate may rise (dB per second)",
                                 min=0.0, max=100.0)

    def __post_init__(self) -> None:
        if self.close_db > self.open_db:
            raise ConfigError("close_db", self.close_db, f"a level <= open_db ({self.open_db})")



class VoiceGate:
    """Energy gate with hysteresis, attack, hold and a tracked noise floor.

    Consumes one level (dBFS) per analysis with the time step ``dt`` (s); emits
    whether voice is present.  Pure and deterministic.
    """

    def __init__(self, params: GateParams | None = None) -> None:
        self.params = params or GateParams()
        self.reset()

    def reset(self) -> None:
        self.open = False
        self.floor_db: float | None = None
        self._above = 0.0
        self._below = 0.0

    def update(self, level: float, dt: float) -> bool:
        p = self.params
        if p.margin_db > 0.0:
            if self.floor_db is None:
                self.floor_db = p.open_db - p.margin_db
            if level < self.floor_db:
                self.floor_db = max(level, -120.0)
            else:
                self.floor_db = min(level, self.floor_db + p.floor_rise_db_s * dt)
            floor = self.floor_db
            loud = level >= p.open_db and level >= floor + p.margin_db
            quiet = level < p.close_db or level < floor + max(0.0, p.margin_db - 3.0)
        else:
            loud = level >= p.open_db
            quiet = level < p.close_db
        if self.open:
            self._below = self._below + dt if quiet else 0.0
            if quiet and self._below * 1000.0 >= p.hold_ms - 1e-6:
                self.open = False
                self._above = 0.0
        else:
            self._above = self._above + dt if loud else 0.0
            if loud and self._above * 1000.0 >= p.attack_ms - 1e-6:
                self.open = True
                self._below = 0.0
        return self.open



class SpeechLikeness:
    """Speech rises and falls with its syllables; a tone, music held at one level or a
    steady noise does not.  Consumes one level (dBFS) per analysis with its time (s) and
    the voice gate; emits True while the level's range over the last ``window_s`` (of
    voiced analyses) is at least ``range_db`` or was within ``hold_s``.  Used to keep the
    viseme path calm on music and noise that open the level gate.

    Once the voice has been speech-like, it stays so while the gate stays open (for at
    most ``sustain_s`` after the last rise and fall): a sustained vowel or a sung note at
    the end of a phrase holds the mouth open instead of fading after ``hold_s``.  A closed
    gate ends it; a steady tone or noise never starts it."""

    def __init__(self, range_db: float = 9.0, window_s: float = 0.6, hold_s: float = 0.6,
                 sustain_s: float = 8.0) -> None:
        self.range_db, self.window_s, self.hold_s, self.sustain_s = range_db, window_s, hold_s, sustain_s
        # the window's levels as monotonic queues: highest first / lowest first
        self._hi: collections.deque[tuple[float, float]] = collections.deque()
        self._lo: collections.deque[tuple[float, float]] = collections.deque()
        self._last = -1e9
        self._latched = False

    def update(self, t: float, level_db: float, voice: bool = True) -> bool:
        if not voice:
            self._latched = False
            return False
        v = max(level_db, -90.0)
        hi, lo = self._hi, self._lo
        while hi and hi[-1][1] <= v:
            hi.pop()
        hi.append((t, v))
        while lo and lo[-1][1] >= v:
            lo.pop()
        lo.append((t, v))
        start = t - self.window_s
        while hi[0][0] < start:
            hi.popleft()
        while lo[0][0] < start:
            lo.popleft()
        if hi[0][1] - lo[0][1] >= self.range_db:
            self._last = t
            self._latched = True
        if self._latched and t - self._last <= self.sustain_s:
            return True
        self._latched = False
        return t - self._last <= self.hold_s
