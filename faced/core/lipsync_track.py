"""Coarticulation: timed phones -> a smooth track of OVR viseme weights.

Pure module (numpy only).  Consumes :class:`Phone` segments (a recogniser's or an
aligner's output, times in seconds of audio); emits, for any times, a ``(T, 15)`` array
of OVR viseme weights (:data:`faced.core.visemes.OVR_VISEMES` order) that
:class:`faced.core.visemes.VisemeShapes` turns into ARKit weights.

The rules (:class:`CoartParams`):

1. each phone becomes its viseme parts (a diphthong glides between two);
2. a silence shorter than ``pause_ms`` inside speech is a stop's closure (a recogniser
   often hears the closure of p/b as silence): with ``gap_closure`` the lips close
   there, otherwise the neighbours share its time; neighbours with the same viseme merge;
   a noise symbol (``+SPN+``: a held vowel or a sung note the recogniser cannot name) is
   a rest without closures (``both`` shows the energy layer's jaw there);
3. no shape shorter than ``min_ms``: a shorter segment that is not a bilabial gives its
   time to its neighbours; a bilabial is widened to ``bilabial_min_ms``;
4. light consonants (DD kk nn SS TH) are articulated inside the mouth, so the lips take
   ``anticipation`` of the next vowel's shape during them (the rounding of "two");
5. neighbours cross-fade over ``blend_ms`` centred on their boundary (a smoothstep,
   never longer than half of either segment), except into a bilabial: the lips reach
   closure ``bilabial_lead_ms`` before the bilabial starts and stay closed to its end.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass

import numpy as np

from faced.core.visemes import BILABIAL, OVR_VISEMES, PHONE_VISEMES, phone_visemes
from faced.schema import opt

__all__ = ["CoartParams", "Phone", "VisemeTrack", "viseme_segments"]

_N = len(OVR_VISEMES)
_IDX = {v: i for i, v in enumerate(OVR_VISEMES)}
_LIGHT = frozenset({"DD", "kk", "nn", "SS", "TH"})
_VOWEL = frozenset({"aa", "E", "ih", "oh", "ou", "RR"})


@dataclass(frozen=True, slots=True)
class Phone:
    """One recognised phone: ARPAbet symbol, start and end (s), confidence in [0, 1]."""

    phone: str
    start: float
    end: float
    confidence: float = 1.0


@dataclass(frozen=True)
class CoartParams:
    """Coarticulation rules (see the module docstring)."""

    blend_ms: float = opt(80.0, "cross-fade between neighbouring visemes", min=0.0, max=500.0)
    min_ms: float = opt(30.0, "shortest shape shown (shorter segments give their time to neighbours)",
                        min=0.0, max=300.0)
    bilabial_lead_ms: float = opt(0.0, "lips reach closure this long before a p/b/m starts",
                                  min=0.0, max=200.0)
    bilabial_min_ms: float = opt(60.0, "shortest lip closure of a p/b/m", min=0.0, max=300.0)
    pause_ms: float = opt(150.0, "silences shorter than this inside speech are a stop's closure",
                          min=0.0, max=2000.0)
    gap_closure: bool = opt(True, "close the lips in such a closure (false: the neighbours meet)")
    edge_closure_ms: float = opt(80.0, "a longer silence starts and ends with the lips closed for this "
                                 "long next to speech (speech leaves from and returns to closed lips)",
                                 min=0.0, max=500.0)
    anticipation: float = opt(0.0, "share of the next vowel's lip shape during a light consonant",
                              min=0.0, max=1.0)


@dataclass(slots=True)
class _Seg:
    vis: str
    start: float
    end: float
    confidence: float
    filler: bool = False          # a recogniser's noise symbol (+SPN+ ...): rest, but no closure


def _is_filler(phone: str) -> bool:
    p = phone.strip().upper().rstrip("012")
    return p not in PHONE_VISEMES or p.startswith("+")


def viseme_segments(phones: list[Phone], params: CoartParams | None = None) -> list[_Seg]:
    """Rules 1-3: ordered, non-overlapping viseme segments (silence not listed)."""
    p = params or CoartParams()
    segs: list[_Seg] = []
    for ph in sorted(phones, key=lambda x: x.start):
        if ph.end <= ph.start:
            continue
        if _is_filler(ph.phone) and ph.phone.strip().upper() != "SIL":
            segs.append(_Seg("sil", ph.start, ph.end, ph.confidence, True))
            continue
        t = ph.start
        for vis, share in phone_visemes(ph.phone):
            e = t + share * (ph.end - ph.start)
            segs.append(_Seg(vis, t, e, ph.confidence))
            t = e
    # 2. short pauses between speech: the neighbours meet in the middle
    out: list[_Seg] = []
    for i, s in enumerate(segs):
        if s.filler:              # noise or held voice the recogniser could not name: no closure
            continue
        if s.vis == "sil":
            inside = 0 < i < len(segs) - 1
            short = (s.end - s.start) * 1000.0 < p.pause_ms
            if inside and short and out and p.gap_closure:
                s = _Seg("PP", s.start, s.end, 0.5 * s.confidence)
            elif inside and short and out:
                mid = 0.5 * (s.start + s.end)
                out[-1].end = mid
                if i + 1 < len(segs):
                    segs[i + 1].start = mid
                continue
            else:
                edge = p.edge_closure_ms / 1000.0
                if edge > 0 and (s.end - s.start) > 2 * edge:
                    if i > 0 and segs[i - 1].vis != "sil":
                        out.append(_Seg("PP", s.start, s.start + edge, 0.5 * s.confidence))
                    if i + 1 < len(segs) and segs[i + 1].vis != "sil":
                        out.append(_Seg("PP", s.end - edge, s.end, 0.5 * s.confidence))
                continue
        if out and out[-1].vis == s.vis and abs(out[-1].end - s.start) < 1e-6:
            out[-1].end = s.end
            continue
        out.append(s)
    # 3. no shape shorter than min_ms
    kept: list[_Seg] = []
    for i, s in enumerate(out):
        dur = (s.end - s.start) * 1000.0
        if s.vis in BILABIAL:
            if dur < p.bilabial_min_ms:
                mid, half = 0.5 * (s.start + s.end), p.bilabial_min_ms / 2000.0
                s.start, s.end = mid - half, mid + half
            kept.append(s)
        elif dur < p.min_ms and len(out) > 1:
            prev = kept[-1] if kept and abs(kept[-1].end - s.start) < 1e-6 else None
            nxt = out[i + 1] if i + 1 < len(out) and abs(out[i + 1].start - s.end) < 1e-6 else None
            if prev is not None and nxt is not None:
                mid = 0.5 * (s.start + s.end)
                prev.end, nxt.start = mid, mid
            elif prev is not None:
                prev.end = s.end
            elif nxt is not None:
                nxt.start = s.start
            else:
                kept.append(s)
        else:
            kept.append(s)
    # widened bilabials may overlap their neighbours: they win
    for i in range(len(kept) - 1):
        a, b = kept[i], kept[i + 1]
        if a.end > b.start:
            if b.vis in BILABIAL and a.vis not in BILABIAL:
                a.end = max(a.start, b.start)
            else:
                b.start = min(b.end, a.end)
    return [s for s in kept if s.end > s.start]


class VisemeTrack:
    """The viseme weights over time for a list of phones (rules 4 and 5).

    ``mix(times)`` -> ``(T, 15)`` weights (rows sum to at most 1; 0 = rest).  Between
    and outside segments the mouth rests (``sil``), fading over ``blend_ms``.
    ``confidence(times)`` is the recogniser's confidence of the segment at each time (0
    where there is none)."""

    def __init__(self, phones: list[Phone], params: CoartParams | None = None) -> None:
        self.params = p = params or CoartParams()
        segs = viseme_segments(phones, p)
        # Insert rests where segments do not touch, so every gap is a real segment.
        full: list[_Seg] = []
        for s in segs:
            if full and s.start - full[-1].end > 1e-6:
                full.append(_Seg("sil", full[-1].end, s.start, 1.0))
            full.append(s)
        self.segments = full
        n = len(full)
        shapes = np.zeros((n + 2, _N))          # padded with rest before and after
        for i, s in enumerate(full):
            row = np.zeros(_N)
            if s.vis != "sil":
                row[_IDX[s.vis]] = 1.0
            if s.vis in _LIGHT and p.anticipation > 0:
                nxt = next((x for x in full[i + 1: i + 3] if x.vis in _VOWEL), None)
                if nxt is not None:
                    row *= 1.0 - p.anticipation
                    row[_IDX[nxt.vis]] += p.anticipation
            shapes[i + 1] = row
        self._shapes = shapes
        self._conf = np.array([0.0] + [s.confidence for s in full] + [0.0])
        # Transition k goes from shape k to shape k + 1 over [t0[k], t1[k]].
        half = p.blend_ms / 2000.0
        bounds = [full[0].start if n else 0.0] + [s.end for s in full]
        durs = [np.inf] + [s.end - s.start for s in full] + [np.inf]
        t0 = np.empty(n + 1)
        t1 = np.empty(n + 1)
        for k, b in enumerate(bounds):
            left, right = durs[k], durs[k + 1]
            into_bilabial = k < n and full[k].vis in BILABIAL
            if into_bilabial:
                end = b - p.bilabial_lead_ms / 1000.0
                t0[k], t1[k] = end - 2.0 * half, end
                lo = (full[k - 1].start + full[k - 1].end) / 2 if k > 0 else -np.inf
                t0[k] = max(t0[k], lo)
                t1[k] = max(t1[k], t0[k])
            elif k > 0 and full[k - 1].vis in BILABIAL:       # released at its end
                t0[k], t1[k] = b, b + min(2.0 * half, right / 2.0)
            else:
                t0[k] = b - min(half, left / 2.0)
                t1[k] = b + min(half, right / 2.0)
        # keep transitions ordered
        for k in range(1, n + 1):
            if t0[k] < t1[k - 1]:
                t0[k] = t1[k - 1]
                t1[k] = max(t1[k], t0[k])
        self._t0, self._t1 = t0, t1
        self._t0l, self._t1l = t0.tolist(), t1.tolist()

    @property
    def end(self) -> float:
        """End time of the last segment (0 when empty)."""
        return self.segments[-1].end if self.segments else 0.0

    def _where(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        t = np.asarray(times, dtype=float)
        k = np.searchsorted(self._t0, t, side="right") - 1     # last transition started
        kk = np.clip(k, 0, len(self._t0) - 1)
        span = self._t1[kk] - self._t0[kk]
        u = np.where(span > 0, (t - self._t0[kk]) / np.where(span > 0, span, 1.0), 1.0)
        u = np.clip(u, 0.0, 1.0)
        w = u * u * (3.0 - 2.0 * u)
        w = np.where(k < 0, 0.0, w)
        return np.clip(k, -1, len(self._t0) - 1), w

    def mix(self, times: np.ndarray | list[float]) -> np.ndarray:
        """``(T, 15)`` OVR viseme weights at ``times`` (s)."""
        k, w = self._where(np.asarray(times, dtype=float))
        k0 = np.maximum(k, 0)
        a, b = self._shapes[k0], self._shapes[k0 + 1]
        out: np.ndarray = (1.0 - w)[:, None] * a + w[:, None] * b
        return out

    def at(self, t: float) -> tuple[np.ndarray, float]:
        """``mix([t])[0]`` and ``confidence([t])[0]`` for one time, without the array
        overhead (the live path asks for one time per audio block)."""
        t0, t1 = self._t0l, self._t1l
        k = bisect.bisect_right(t0, t) - 1
        if k < 0:
            k, w = -1, 0.0
        else:
            k = min(k, len(t0) - 1)
            span = t1[k] - t0[k]
            u = min(1.0, max(0.0, (t - t0[k]) / span)) if span > 0 else 1.0
            w = u * u * (3.0 - 2.0 * u)
        k0 = max(k, 0)
        row = self._shapes[k0] if w == 0.0 else self._shapes[k0 + 1] if w == 1.0 else \
            (1.0 - w) * self._shapes[k0] + w * self._shapes[k0 + 1]
        i = min(max(k + 1 if w >= 0.5 else k, 0), len(self._conf) - 1)
        return row.copy(), float(self._conf[i])

    def confidence(self, times: np.ndarray | list[float]) -> np.ndarray:
        """The confidence of the segment nearest in the track at each time."""
        k, w = self._where(np.asarray(times, dtype=float))
        i = np.where(w >= 0.5, k + 1, k).clip(0, len(self._conf) - 1)
        out: np.ndarray = self._conf[i]
        return out
