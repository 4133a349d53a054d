"""Offline lip-sync over an audio file: one dict per output frame, not paced.

Consumes a WAV/FLAC/OGG file (read through :class:`faced.devices.audio.FileInput` in
large blocks, as fast as possible) and emits, for output frame ``i`` at ``t = i / rate``
seconds, the analysis of the window that ends at ``t``::

    {"i": 0, "t": 0.0, "lipsync": {"kiss": .., "lipsClosed": .., "jaw": ..},
     "voice": false, "weights": {ARKit name: value}}

With ``method = "energy"``, ``weights`` are the ``mapping`` of the three shapes while the
voice gate is open and 0 (for the same channels) while it is closed; ``lipsync`` is the
paper's raw output.  With ``adapt`` (default) the bands follow the speaker's pitch and
the threshold the speaker's level (:mod:`faced.core.lipsync_adapt`).  With
``"phonemes"`` the weights come from the visemes of the phones PocketSphinx recognises
in the whole file (or, given ``transcript``, of that text aligned to the audio), through
the coarticulation rules of
:mod:`faced.core.lipsync_track`; recognised phones are corrected by the acoustic
lip-closure and rounding cues (``closure``, ``rounding``: :mod:`faced.core.lipsync_closure`,
:mod:`faced.core.lipsync_round`; None = their defaults); with ``"both"`` those visemes are shown while the
energy analysis hears voice that rises and falls like speech (its gate and
:class:`~faced.core.lipsync_gate.SpeechLikeness`, faded over ``fade_ms``), so noise
and music the recogniser mistakes for phones leave the mouth calm, and jawOpen is
shared with the energy layer (:func:`faced.core.visemes.share_jaw`).  Those frames add ``"viseme"`` (the
strongest OVR viseme, or ``"sil"``), ``"rhubarb"`` and ``"vrm"`` (the same in those
sets).  The
analysis runs once per output frame (``analysis_rate = rate``), with ``smoothness``
converted so that it means the same at any ``rate``.  Frame 0 (t = 0, an empty window)
is all zero; the last frame is the last whole ``1 / rate`` step inside the file.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from typing import Any

import numpy as np

from faced.core import lipsync as ls
from faced.core import visemes as vz
from faced.core.lipsync_track import CoartParams, Phone, VisemeTrack
from faced.errors import ConfigError

__all__ = ["METHODS", "process_audio", "viseme_track"]

#: The lip-sync methods; ``"both"`` measured best (docs/lipsync.md).
METHODS = ("energy", "phonemes", "both")


def process_audio(path: str | os.PathLike[str], rate: float = 60.0, *, threshold: float = 0.5,
                  smoothness: float = 0.6, vocal_tract: float = 1.0,
                  gate: ls.GateParams | dict[str, Any] | None = None,
                  mapping: dict[str, dict[str, float]] | None = None,
                  close_within_jaw: bool = True, reference_rate: int = 48000,
                  remove_dc: bool = True, block: int = 1 << 16, digits: int | None = 5,
                  stats: dict[str, Any] | None = None, method: str = "energy",
                  transcript: str | None = None, coart: CoartParams | None = None,
                  visemes: dict[str, dict[str, float]] | None = None,
                  fade_ms: float = 60.0, adapt: bool = True,
                  closure: Any = None, rounding: Any = None) -> Iterator[dict[str, Any]]:
    """Yield one frame dict per ``1 / rate`` s of the file (see the module docstring).

    Raises :class:`~faced.errors.DeviceError` for an unreadable or unsupported file and
    ConfigError for out-of-range parameters.  If ``stats`` is a dict it is filled with
    the input's ``rate``, ``frames``, ``channels`` and the analyser's counters
    (``clipped_samples``, ``bad_samples``, ``dc_windows``) when the generator finishes.
    """
    from faced.devices.audio import FileInput

    if isinstance(rate, bool) or not isinstance(rate, (int, float)) or not 5.0 <= rate <= 1000.0:
        raise ConfigError("rate", rate, "output frames per second in 5 .. 1000")
    if isinstance(gate, dict):
        from faced import schema
        gate = schema.build(ls.GateParams, gate, "gate")
    assert gate is None or isinstance(gate, ls.GateParams)
    params = ls.with_params(ls.LipsyncParams(reference_rate=reference_rate, remove_dc=remove_dc),
                            threshold=threshold, smoothness=smoothness, vocal_tract=vocal_tract,
                            analysis_rate=float(rate))
    if method not in METHODS:
        raise ConfigError("method", method, "one of " + ", ".join(METHODS))
    table = ls.LipsyncMapping(mapping, close_within_jaw)
    zeros = {n: 0.0 for n in table.names}
    src = FileInput(path, block=block, realtime=False).open()
    from faced.core.lipsync_adapt import AdaptParams
    analyser = ls.LipsyncAnalyser(src.rate, params, gate, AdaptParams() if adapt else None)
    if method != "energy":
        yield from _with_visemes(path, rate, src, analyser, table, method, transcript, coart, visemes,
                                 fade_ms, digits, stats, closure, rounding)
        return

    def r(v: float) -> float:
        return round(v, digits) if digits is not None else v

    def out(i: int, f: ls.LipsyncFrame) -> dict[str, Any]:
        weights = table.weights(f.kiss, f.lips_closed, f.jaw) if f.voice else zeros
        return {"i": i, "t": r(i / rate),
                "lipsync": {"kiss": r(f.kiss), "lipsClosed": r(f.lips_closed), "jaw": r(f.jaw)},
                "voice": bool(f.voice), "weights": {k: r(v) for k, v in weights.items()}}

    i = 0
    yield out(i, analyser.analyse_window(np.zeros(analyser.n_fft), t=0.0))
    for blk in src.blocks():
        for f in analyser.feed(blk.samples):
            i += 1
            yield out(i, f)
    if stats is not None:
        s = analyser.stats
        stats.update({"rate": src.rate, "frames": src.frames, "channels": src.channels,
                      "format": src.format, "clipped_samples": s.clipped_samples,
                      "bad_samples": s.bad_samples, "dc_windows": s.dc_windows,
                      "output_frames": i + 1})


def viseme_track(samples: np.ndarray, rate: int, transcript: str | None = None,
                 coart: CoartParams | None = None, notes: list[str] | None = None
                 ) -> tuple[VisemeTrack, list[Phone]]:
    """The coarticulated viseme track of a whole recording: PocketSphinx's phones, or
    ``transcript`` aligned to the audio (when the alignment fails, the phones are
    recognised and ``notes`` gets why).  DeviceError when PocketSphinx is missing."""
    from faced.devices.phonemes import PhoneRecogniser
    from faced.errors import DeviceError

    rec = PhoneRecogniser()
    if transcript:
        try:
            phones = rec.align(samples, rate, transcript)
            return VisemeTrack(phones, coart), phones
        except DeviceError as err:
            if notes is not None:
                notes.append(f"{err}; the phones were recognised instead")
    phones = rec.recognise(samples, rate)
    return VisemeTrack(phones, coart), phones


def _with_visemes(path: Any, rate: float, src: Any, analyser: ls.LipsyncAnalyser,
                  table: ls.LipsyncMapping, method: str, transcript: str | None,
                  coart: CoartParams | None, visemes: dict[str, dict[str, float]] | None, fade_ms: float,
                  digits: int | None, stats: dict[str, Any] | None, closure: Any = None,
                  rounding: Any = None) -> Iterator[dict[str, Any]]:
    from faced import channels
    from faced.core.lipsync_closure import ClosureParams, apply_closure, closure_cue, coart_for, dips_db, \
        onset_closure
    from faced.devices.audio import read_file

    x, fs = read_file(path)
    notes: list[str] = []
    track, phones = viseme_track(x, fs, transcript, coart, notes)
    recognised = not transcript or bool(notes)            # no transcript, or its alignment failed
    if recognised:            # the acoustic closure cue replaces the closures guessed from silences
        track = VisemeTrack(phones, coart_for(coart, closure))
    shapes = vz.VisemeShapes(visemes)
    frames = [analyser.analyse_window(np.zeros(analyser.n_fft), t=0.0)]
    for i in range(0, x.size, 1 << 16):
        frames += analyser.feed(x[i: i + (1 << 16)])
    times = np.arange(len(frames)) / rate
    mix = track.mix(times)
    cp = closure or ClosureParams()
    level, voice = np.array([f.level_db for f in frames]), np.array([f.voice for f in frames])
    dips = dips_db(times, level, voice, cp.window_ms)
    if recognised and cp.enabled:
        mix = apply_closure(mix, closure_cue(times, level, voice, cp, dips), cp, dips)
    from faced.core.lipsync_gate import SpeechLikeness
    from faced.core.lipsync_round import RoundParams, apply_rounding, formant_track, nucleus_rounding, \
        rounding_track
    like = SpeechLikeness()
    voiced = np.array([like.update(i / rate, f.level_db, f.voice) for i, f in enumerate(frames)], dtype=bool)
    rp = rounding or RoundParams()
    if recognised and rp.applies(analyser.params.vocal_tract):
        vt = analyser.params.vocal_tract
        cue = rp.cue(rounding_track(x, fs, times, vt), formant_track(x, fs, times, vt) if rp.formant_share else None)
        # missed vowels only where the voice sounds like speech (loud steady music is a "nucleus" too)
        mix = nucleus_rounding(apply_rounding(mix, cue, rp), cue, np.where(voiced, dips, np.inf), rp)
    if method == "both":
        gain = _gate_gain(voiced, rate, fade_ms)
        mix = mix * gain[:, None]
        # speech leaves from closed lips: where the gate's gain is down, before voice starts
        mix[:, vz.OVR_VISEMES.index("PP")] = np.minimum(
            1.0, mix[:, vz.OVR_VISEMES.index("PP")] + (1.0 - gain) * onset_closure(times, voiced, cp))
    vec = shapes.vectors(mix)
    if method == "both":
        jaw = list(table.names).index("jawOpen") if "jawOpen" in table.names else None
        e_jaw = np.array([float(table.values(f.kiss, f.lips_closed, f.jaw)[jaw]) if jaw is not None else 0.0
                          for f in frames])
        vec = vz.share_jaw(vec, e_jaw * gain, mix, shapes.closed_jaw)
    names = [channels.CHANNEL_NAMES[i] for i in np.flatnonzero(shapes.mask)]
    cols = np.flatnonzero(shapes.mask)
    strongest = mix.argmax(axis=1)
    rest = mix.max(axis=1) < 0.25

    def r(v: float) -> float:
        return round(v, digits) if digits is not None else v

    for i, f in enumerate(frames):
        vis = "sil" if rest[i] else vz.OVR_VISEMES[int(strongest[i])]
        phone = _phone_at(phones, times[i]) if not rest[i] else "SIL"
        yield {"i": i, "t": r(i / rate),
               "lipsync": {"kiss": r(f.kiss), "lipsClosed": r(f.lips_closed), "jaw": r(f.jaw)},
               "voice": bool(f.voice), "viseme": vis, "rhubarb": vz.PHONE_RHUBARB.get(phone, "X"),
               "vrm": vz.PHONE_VRM.get(phone, ""),
               "weights": {n: r(float(vec[i, c])) for n, c in zip(names, cols)}}
    if stats is not None:
        s = analyser.stats
        stats.update({"rate": src.rate, "frames": src.frames, "channels": src.channels,
                      "format": src.format, "clipped_samples": s.clipped_samples,
                      "bad_samples": s.bad_samples, "dc_windows": s.dc_windows,
                      "output_frames": len(frames), "phones": len(phones), "method": method,
                      "notes": notes})


def _gate_gain(voice: np.ndarray, rate: float, fade_ms: float) -> np.ndarray:
    """The voice gate as a gain in [0, 1] that moves by at most one frame's share of
    ``fade_ms`` per frame (in both directions: no snap)."""
    step = 1.0 if fade_ms <= 0 else min(1.0, 1000.0 / (rate * fade_ms))
    out = np.empty(voice.size)
    g = 0.0
    for i, v in enumerate(voice):
        g = min(1.0, g + step) if v else max(0.0, g - step)
        out[i] = g
    return out


def _phone_at(phones: list[Phone], t: float) -> str:
    for p in phones:
        if p.start <= t < p.end:
            return p.phone.rstrip("012").upper()
    return "SIL"
