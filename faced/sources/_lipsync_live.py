"""Live lip-sync: the energy layer at once, visemes from phones with a bounded look-ahead.

:class:`LiveLipsync` consumes mono audio blocks (``feed``, on the audio thread) and emits
the mouth (``output``).  It has no threads of its own: the lipsync source calls
:meth:`LiveLipsync.recognise` on a worker thread (PocketSphinx stays off the audio and
tick threads); the benchmark calls it in line.

* ``method = "energy"``: Llorach's analysis of the window ending with each block, no
  delay (the mapping of kiss, lipsClosed and jaw, as before).
* ``"phonemes"``: the coarticulated visemes of the phones recognised so far, shown for the
  audio ``lookahead_ms`` ago, so that the recogniser has heard what follows (the
  ``audio_delay_ms`` hint in status says how much to delay the audio to match).
* ``"both"``: the visemes, their jawOpen averaged with the energy layer's (taken at the
  same delayed time), both shown while the energy gate hears voice that rises and
  falls like speech (:class:`faced.core.lipsync_gate.SpeechLikeness`; faded over
  ``fade_ms``): music or noise the recogniser mistakes for phones leaves the mouth calm.
  When the recogniser is missing or failed, ``phonemes`` and ``both`` fall back to the
  energy layer (``fallback`` says why) so the mouth keeps moving.
"""

from __future__ import annotations

import collections
import threading
from dataclasses import dataclass
from collections.abc import Callable
from typing import Any, Literal

import numpy as np

from faced import channels
from faced.core import lipsync as ls
from faced.core.lipsync_adapt import AdaptParams
from faced.core.lipsync_closure import ClosureParams, PeakTracker, closure_row, coart_for, dip_at, onset_row
from faced.core.lipsync_gate import SpeechLikeness
from faced.core.lipsync_round import RoundingCue, RoundParams, nucleus_row, rounding_row
from faced.core.lipsync_track import CoartParams, VisemeTrack
from faced.core.visemes import OVR_VISEMES, VisemeShapes, share_jaw
from faced.errors import DeviceError
from faced.schema import opt

__all__ = ["LiveLipsync", "LiveOptions", "LiveOutput"]

_JAW = channels.INDEX["jawOpen"]
_ADAPT = AdaptParams()


@dataclass(frozen=True)
class LiveOptions:
    method: Literal["energy", "phonemes", "both"] = opt(
        "both", "energy (Llorach's bands, no delay), phonemes (visemes from PocketSphinx's phones) or "
        "both (visemes, jaw shared with the energy layer, gated by its voice detector): the best measured")
    lookahead_ms: float = opt(120.0, "phonemes/both: how far behind the audio the mouth is shown, so the "
                              "recogniser has heard the next phone (the audio_delay_ms hint)",
                              min=0.0, max=150.0)
    fade_ms: float = opt(60.0, "both: fade of the voice gate's gain", min=0.0, max=1000.0)
    coart: CoartParams = opt(CoartParams(), "coarticulation rules (blend_ms, min_ms, bilabial_lead_ms, "
                             "bilabial_min_ms, pause_ms, gap_closure, edge_closure_ms, anticipation)")
    closure: ClosureParams = opt(ClosureParams(), "the acoustic lip-closure cue (level dips inside speech: "
                                 "enabled, window_ms, start_db, full_db, open_consonant_weight)")
    rounding: RoundParams = opt(RoundParams(), "the acoustic lip-rounding cue (the spectrum's centroid, "
                                "low on rounded vowels: enabled, weight, certainty, spread_hz, round_hz)")
    visemes: dict[str, dict[str, float]] = opt(
        {}, "OVR viseme -> {ARKit channel = weight}, replacing faced's shapes for those visemes")
    queue_blocks: int = opt(256, "audio blocks waiting for the recogniser before the oldest is dropped",
                            min=4, max=100000)
    batch_ms: float = opt(20.0, "the recogniser takes the queued audio in batches of at least this much "
                          "(fewer, longer calls: less CPU and fewer thread hand-offs on the audio path)",
                          min=0.0, max=100.0)
    refresh_ms: float = opt(20.0, "the recogniser's partial phones (and the viseme track) are refreshed after "
                            "this much audio (40 ms saves ~4 % CPU but loosens a known text's alignment)",
                            min=10.0, max=100.0)


@dataclass(frozen=True, slots=True)
class LiveOutput:
    """One output: channel ``values`` (full vector) over ``mask``; ``voice`` the gate at the
    shown time; ``confidence``; ``audio_t`` the audio time shown (s since the first
    block); ``viseme`` the strongest OVR viseme or "sil"; ``frame`` the energy analysis of
    the newest block."""

    values: np.ndarray
    mask: np.ndarray
    voice: bool
    confidence: float
    audio_t: float
    viseme: str
    frame: ls.LipsyncFrame


class LiveLipsync:
    """See the module docstring.  ``rate`` is the input's; ``recogniser`` a ready
    :class:`faced.devices.phonemes.StreamingPhones` (None: made on first use; pass
    ``False`` to run without one); ``decoder`` gives a loaded PocketSphinx allphone
    decoder for it when it is made, or None (then it is loaded there, which holds the GIL
    for about 0.3 s)."""

    def __init__(self, rate: int, options: LiveOptions | None = None,
                 params: ls.LipsyncParams | None = None, gate: ls.GateParams | None = None,
                 mapping: ls.LipsyncMapping | None = None, recogniser: Any = None,
                 adapt: AdaptParams | None = _ADAPT,
                 decoder: Callable[[], Any] | None = None) -> None:
        self.rate = int(rate)
        self.options = o = options or LiveOptions()
        self.analyser = ls.LipsyncAnalyser(rate, params, gate, adapt)
        self.mapping = mapping or ls.LipsyncMapping()
        self.shapes = VisemeShapes(o.visemes)
        self.uses_phones = o.method != "energy"
        self.mask = self.mapping.mask | self.shapes.mask if self.uses_phones else self.mapping.mask.copy()
        self.delay_s = o.lookahead_ms / 1000.0 if self.uses_phones else 0.0
        self.fallback = ""                       # why the phones are not used ("" = they are)
        self._rec = recogniser
        names = list(self.mapping.names)
        self._jaw_i = names.index("jawOpen") if "jawOpen" in names else -1
        self._decoder = decoder
        self._queue: collections.deque[tuple[np.ndarray, bool]] = collections.deque(maxlen=o.queue_blocks)
        # samples queued = put - taken - dropped; each counter has one writer (no lock)
        self._put = self._taken = self._dropped = 0
        self._batch = int(round(o.batch_ms / 1000.0 * self.rate))
        self.dropped_blocks = 0
        self._coart = coart_for(o.coart, o.closure)
        self._track = VisemeTrack([], self._coart)
        self._track_lock = threading.Lock()
        # (t, energy jawOpen, speech-like voice, level dB, gate, rounding cue) per analysed block
        self._history: collections.deque[tuple[float, float, bool, float, bool, float]] = \
            collections.deque(maxlen=2048)
        self._rounding = RoundingCue(rate) if self.uses_phones and o.rounding.enabled else None
        self._rd, self._rd_t = 0.0, -1.0
        self._peaks = PeakTracker(o.closure.window_ms / 1000.0)
        self._gain = 0.0
        self._pending_text: str | None = None
        self._text: Any = None                   # a TextAligner while a known text is spoken
        self.text_state: dict[str, Any] = {}     # status: the known text's progress
        self._speechlike = SpeechLikeness()
        self._audio_t = 0.0
        self._prev_t = 0.0
        self._last: LiveOutput | None = None
        self._last_frame: ls.LipsyncFrame | None = None
        if self.uses_phones and recogniser is False:
            self.fallback = "no phone recogniser"

    # ---- audio thread -------------------------------------------------------------------
    def feed(self, samples: np.ndarray) -> ls.LipsyncFrame | None:
        """Analyse a block at once (energy layer) and queue it for the recogniser."""
        f = self.analyser.feed_block(samples)
        if f is None:
            return None
        self._audio_t = f.t
        jaw = float(self.mapping.values(f.kiss, f.lips_closed, f.jaw)[self._jaw_i]) if self._jaw_i >= 0 else 0.0
        rd = 0.0
        if self._rounding is not None:
            self._rounding.feed(samples)
            if f.voice:                 # at most every 20 ms of audio (a 25 ms window; offline 1/60 s)
                if f.t - self._rd_t >= 0.02:
                    vt, rp = self.analyser.params.vocal_tract, self.options.rounding
                    hz, f2 = self._rounding.measure(vt, rp.formant_share > 0.0)
                    self._rd = rp.cue1(hz, f2 if rp.formant_share > 0.0 else None)
                    self._rd_t = f.t
                rd = self._rd
        self._history.append((f.t, jaw, self._speechlike.update(f.t, f.level_db, f.voice), f.level_db, f.voice,
                              rd))
        self._peaks.add(f.t, f.level_db, f.voice)
        if self.uses_phones and not self.fallback:
            if len(self._queue) == self._queue.maxlen:
                self.dropped_blocks += 1
                try:
                    self._dropped += self._queue[0][0].size      # the block the append drops
                except IndexError:                               # the worker took it meanwhile
                    pass
            x = np.asarray(samples, dtype=np.float64).reshape(-1)
            self._queue.append((x, f.voice))
            self._put += x.size
        self._last_frame = f
        return f

    # ---- worker thread ------------------------------------------------------------------
    @property
    def ready(self) -> bool:
        """Whether a batch (``batch_ms``) of audio waits for :meth:`recognise`."""
        return self.uses_phones and not self.fallback and self._put - self._taken - self._dropped >= self._batch

    def recognise(self, force: bool = False) -> int:
        """Give the queued blocks to the recogniser, in one call per run of blocks with the
        same voice flag, and rebuild the viseme track; returns the number of blocks
        consumed (0 while less than a batch waits, unless ``force``).  A recogniser that
        cannot load sets ``fallback``."""
        if not self.uses_phones or self.fallback or not (force or self.ready):
            return 0
        if self._rec is None:
            try:
                from faced.devices.phonemes import StreamingPhones
                dec = self._decoder() if self._decoder is not None else None
                self._rec = StreamingPhones(self.rate, dec, refresh_s=self.options.refresh_ms / 1000.0)
            except DeviceError as err:
                self.fallback = str(err)
                self._queue.clear()
                return 0
        n = 0
        before = self._rec.version
        run: list[np.ndarray] = []
        run_voice = False
        while self._queue:
            x, voice = self._queue.popleft()
            self._taken += x.size
            n += 1
            if run and voice != run_voice:
                self._rec.feed(run[0] if len(run) == 1 else np.concatenate(run), run_voice)
                run = []
            run.append(x)
            run_voice = voice
        if run:
            self._rec.feed(run[0] if len(run) == 1 else np.concatenate(run), run_voice)
        if self._pending_text is not None:
            self._start_text()
        if self._rec.version != before:
            since = self._audio_t - self.delay_s - 1.0
            phones = self._rec.phones(since)
            al = self._text
            if al is not None:
                placed = al.update(self._rec.phones(al.start))
                phones = [q for q in phones if q.end <= al.start] + [q for q in placed if q.end >= since]
                if al.done and (not placed or placed[-1].end < self._rec.position - 1.0):
                    self._text = None                   # spoken: back to recognised phones
                    self.text_state = {**self.text_state, "done": True, "placed": al.matched}
                else:
                    self.text_state = {**self.text_state, "placed": al.matched}
            track = VisemeTrack(phones, self._coart)
            with self._track_lock:
                self._track = track
        return n

    # ---- known text (any thread) ----------------------------------------------------------
    def set_text(self, text: str) -> None:
        """The text about to be spoken (a TTS engine's): its phones are aligned to the
        recognised ones as they come (:mod:`faced.core.lipsync_text`), from the next
        :meth:`recognise` on.  A new text replaces one not yet spoken."""
        self._pending_text = str(text)

    def _start_text(self) -> None:
        from faced.core.lipsync_text import TextAligner
        from faced.devices.phonemes import text_phones

        text, self._pending_text = self._pending_text or "", None
        missing: list[str] = []
        phones = text_phones(text, missing)
        assert self._rec is not None
        self._text = TextAligner(phones, start=self._rec.position) if phones else None
        self.text_state = {"words": len(text.split()), "phones": len(phones), "placed": 0, "done": not phones,
                           "unknown_words": missing[:10]}

    # ---- output (audio or tick thread) --------------------------------------------------
    def output(self) -> LiveOutput | None:
        """The mouth for the newest block: now (energy) or ``delay_s`` ago (phonemes)."""
        f = self._last_frame
        if f is None:
            return None
        o = self.options
        if not self.uses_phones or self.fallback:
            values, mask = self.mapping.vector(f.kiss, f.lips_closed, f.jaw)
            out = LiveOutput(values, mask, f.voice, 1.0 if f.voice else 0.0, f.t, "", f)
            self._last = out
            return out
        t = f.t - self.delay_s
        e_jaw, voice, level, gate, rd, t_on = self._energy_at(t)
        with self._track_lock:
            track = self._track
        mix, conf = track.at(t)
        peak = self._peaks.peak(t) if gate else 0.0
        dip = peak - max(level, -90.0) if gate else float("inf")
        if o.closure.enabled and gate:
            mix = closure_row(mix, dip_at(level, peak, o.closure), o.closure, dip)
        if self._rounding is not None and gate and self._text is None and \
                o.rounding.applies(self.analyser.params.vocal_tract):
            mix = rounding_row(mix, rd, o.rounding)
            if voice:               # missed vowels only in speech-like voice (steady music is loud too)
                mix = nucleus_row(mix, rd, dip, o.rounding)
        if o.method == "both":
            dt = max(0.0, f.t - self._prev_t)
            step = 1.0 if o.fade_ms <= 0 else min(1.0, dt * 1000.0 / o.fade_ms)
            self._gain = min(1.0, self._gain + step) if voice else max(0.0, self._gain - step)
            mix = mix * self._gain
            w = min(o.closure.onset_ms / 1000.0, self.delay_s)
            if o.closure.enabled and w > 0.0 and not voice and t_on - t <= w:      # speech starts soon
                mix = onset_row(mix, self._gain, min(1.0, max(0.0, 2.0 * (1.0 - (t_on - t) / w))))
        vec = self.shapes.vectors(mix)
        if o.method == "both":
            vec = share_jaw(vec, e_jaw * self._gain, mix, self.shapes.closed_jaw)
        self._prev_t = f.t
        full = np.where(self.mask, vec, 0.0)
        strongest = int(mix.argmax())
        vis = OVR_VISEMES[strongest] if mix[strongest] >= 0.25 else "sil"
        conf = conf if voice else 0.0
        out = LiveOutput(full, self.mask.copy(), voice, conf, t, vis, f)
        self._last = out
        return out

    def _energy_at(self, t: float) -> tuple[float, bool, float, bool, float, float]:
        """The energy layer at audio time ``t`` (the newest frame at or before it; closed
        before the first): its jawOpen, speech-like voice, level (dB), gate and rounding
        cue (0 spread .. 1 rounded), and the time of the first speech-like frame after
        ``t`` (inf: none yet)."""
        t_on = float("inf")
        for ft, jaw, voice, level, gate, rd in reversed(self._history):
            if ft <= t + 1e-9:
                return jaw, voice, level, gate, rd, t_on
            if voice:
                t_on = ft
        return 0.0, False, -200.0, False, 0.0, t_on
