"""The ``lipsync`` source: the mouth from speech audio, or from a TTS engine's visemes.

Consumes audio blocks from one input (``input``: ``mic`` through PortAudio, ``file``
through libsndfile, ``stdin`` raw PCM, or ``none``) and analyses each block as it
arrives (:mod:`faced.sources._lipsync_live`: Llorach et al. 2016's energy analysis at
once, and with ``method = "phonemes"`` or ``"both"`` the visemes of the phones
PocketSphinx recognises on a worker thread, shown ``lookahead_ms`` behind the audio);
emits one sample per block over the mouth and jaw channels, with ``capture_mono`` (the
capture time of the block) in its extra.  While the voice gate is open the samples
carry confidence 1; when it closes the last shape is held with confidence 0, so the
fusion fades the mouth back to the layers below (webcam, rig) instead of snapping.

Also consumes commands (control endpoint, or OSC ``/faced/<name>/<command>``; see
protocol/osc-lipsync.md): ``viseme`` (an OVRLipSync viseme and weight), ``visemes``
(pairs), ``weights`` (ARKit name/value pairs), ``energies`` (band energies run through
the paper's formulas), ``shapes`` (kiss, lipsClosed, jaw), ``release`` and ``params``.
A command drives the mouth for ``command_hold_ms`` after it arrives, over the audio.

The microphone is opt-in: the embedded default is ``input = "none"``.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from faced.core import lipsync as ls
from faced.core.frame import Sample
from faced.core.lipsync_adapt import AdaptParams
from faced.core.lipsync_closure import ClosureParams
from faced.core.lipsync_round import RoundParams
from faced.core.lipsync_track import CoartParams
from faced.errors import ConfigError, DeviceError
from faced.schema import opt
from faced.sources.base import Source
from faced.sources._lipsync_commands import LipsyncCommands, _Command
from faced.sources._lipsync_live import LiveLipsync, LiveOptions

__all__ = ["SOURCE", "LipsyncOptions", "LipsyncSource"]


@dataclass(frozen=True)
class LipsyncOptions:
    input: Literal["mic", "file", "stdin", "none"] = opt(
        "none", "audio input: mic (PortAudio), file (WAV/FLAC/OGG), stdin (raw PCM) or none "
        "(commands only; the default: faced does not listen unless asked)")
    device: str = opt("", "microphone: PortAudio device name (substring) or index; '' = default input; "
                      "'pulse' or 'pipewire' for the sound server")
    pulse_source: str = opt("", "PulseAudio/PipeWire source to record from through the 'pulse' device "
                            "(sets PULSE_SOURCE), e.g. 'alsa_input.usb-...' or 'vsink.monitor'")
    rate: int = opt(0, "microphone sample rate in Hz; 0 = the device's default", min=0, max=384000)
    block: int = opt(512, "frames per audio block (microphone and file)", min=16, max=65536)
    channels: int = opt(1, "microphone channels to open (mixed down to mono)", min=1, max=64)
    latency: Literal["low", "high"] = opt("low", "microphone: PortAudio's suggested input latency")
    file: str = opt("", "audio file for input = 'file' (WAV, FLAC, OGG)")
    loop: bool = opt(False, "file: start again at the end")
    realtime: bool = opt(True, "file/stdin: pace blocks in real time (false: as fast as they are read)")
    pcm_format: Literal["s16le", "s16be", "s24le", "s32le", "f32le", "f64le", "u8"] = opt(
        "s16le", "stdin: sample format of the raw PCM")
    pcm_rate: int = opt(16000, "stdin: sample rate in Hz", min=1000, max=384000)
    pcm_channels: int = opt(1, "stdin: interleaved channels (mixed down to mono)", min=1, max=64)
    threshold: float = opt(0.5, "sensitivity (the paper's threshold)", min=-1.0, max=2.0)
    smoothness: float = opt(0.6, "spectral smoothing (Web Audio smoothingTimeConstant at 60 analyses/s)",
                            min=0.0, max=0.99)
    vocal_tract: float = opt(1.0, "vocal-tract factor: band edges are multiplied by it (>1: shorter "
                             "vocal tract, e.g. children)", min=0.25, max=4.0)
    analysis_rate: float = opt(60.0, "analyses per second of audio", min=5.0, max=1000.0)
    gate: ls.GateParams = opt(ls.GateParams(), "voice-activity gate (open_db, close_db, attack_ms, "
                              "hold_ms, margin_db, floor_rise_db_s)")
    mapping: dict[str, dict[str, float]] = opt(
        ls.DEFAULT_MAPPING, "shape -> {ARKit channel = coefficient} for kiss, lipsClosed, jaw")
    close_within_jaw: bool = opt(True, "keep mouthClose <= jawOpen (ARKit's mouthClose is a corrective)")
    command_hold_ms: float = opt(300.0, "how long a viseme/weights/energies command drives the mouth",
                                 min=10.0, max=60000.0)
    retry_s: float = opt(5.0, "file/stdin: seconds before trying an input again after an error",
                         min=0.1, max=3600.0)
    method: Literal["energy", "phonemes", "both"] = opt(
        "both", "energy (Llorach's bands, no delay), phonemes (visemes of PocketSphinx's phones) or both "
        "(visemes, jaw shared with the energy layer, gated by its voice detector; the best measured)")
    analysis: Literal["block", "hop"] = opt(
        "block", "block: analyse the newest window on the arrival of each audio block (lowest latency); "
        "hop: once per 1/analysis_rate of audio (energy method only)")
    lookahead_ms: float = opt(120.0, "phonemes/both: the mouth shows the audio this long ago, so the "
                              "recogniser has heard what follows (status: audio_delay_ms)", min=0.0, max=150.0)
    voice_fade_ms: float = opt(60.0, "both: fade of the voice gate's gain on the visemes", min=0.0, max=1000.0)
    coart: CoartParams = opt(CoartParams(), "coarticulation rules (see docs/lipsync.md)")
    closure: ClosureParams = opt(ClosureParams(), "phonemes/both: the acoustic lip-closure cue (level dips "
                                 "inside speech), fused with the recognised visemes (docs/lipsync.md)")
    rounding: RoundParams = opt(RoundParams(), "phonemes/both: the acoustic lip-rounding cue ("
                                "the spectrum's centroid), fused with the recognised vowels (docs/lipsync.md)")
    visemes: dict[str, dict[str, float]] = opt(
        {}, "OVR viseme -> {ARKit channel = weight}, replacing faced's shapes for those visemes")
    adapt: bool = opt(True, "block analysis: the bands follow the speaker's pitch and the threshold "
                      "the speaker's level (any voice; docs/lipsync.md)")

    def __post_init__(self) -> None:
        if self.input == "file" and not self.file:
            raise ConfigError("file", self.file, "a path to a WAV, FLAC or OGG file (input = 'file')")
        ls.LipsyncMapping(self.mapping, self.close_within_jaw)   # validates the names
        from faced.core.visemes import VisemeShapes
        VisemeShapes(self.visemes)
        if self.analysis == "hop" and self.method != "energy":
            raise ConfigError("analysis", self.analysis, "'block' with method 'phonemes' or 'both'")

    def live(self) -> LiveOptions:
        return LiveOptions(method=self.method, lookahead_ms=self.lookahead_ms, fade_ms=self.voice_fade_ms,
                           coart=self.coart, closure=self.closure, rounding=self.rounding,
                           visemes=self.visemes)

    def params(self) -> ls.LipsyncParams:
        return ls.LipsyncParams(threshold=self.threshold, smoothness=self.smoothness,
                                vocal_tract=self.vocal_tract, analysis_rate=self.analysis_rate)


@dataclass
class _Audio:
    rate: int = 0
    voice: bool = False
    level_db: float = -200.0
    shapes: dict[str, float] = field(default_factory=lambda: {"kiss": 0.0, "lipsClosed": 0.0, "jaw": 0.0})
    held: np.ndarray | None = None
    viseme: str = ""
    fallback: str = ""


class LipsyncSource(LipsyncCommands, Source):
    kind = "lipsync"
    Options = LipsyncOptions
    LAYER_DEFAULTS = {"priority": 50, "mode": "override", "mask": ["mouth", "jaw"],
                      "fade_ms": 150.0, "stale_ms": 250.0}

    def __init__(self, name: str, options: Any = None, context: Any = None) -> None:
        super().__init__(name, options, context)
        o: LipsyncOptions = self.options
        self.mapping = ls.LipsyncMapping(o.mapping, o.close_within_jaw)
        self._params = o.params()
        self._state_lock = threading.Lock()
        self._analyser: ls.LipsyncAnalyser | None = None
        self._audio = _Audio()
        self._cmd: _Command | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._input_desc: str = o.input
        self._last_stats = ls.InputStats()
        self._live: LiveLipsync | None = None
        self._pending_text: str | None = None      # a `text` command before the first audio block
        self._wake = threading.Event()
        self._worker: threading.Thread | None = None
        self._decoder: Any = None                  # loaded by the worker at start, before audio flows
        self._decoder_error = ""

    # ---- lifecycle ----------------------------------------------------------------------
    def _open(self) -> None:
        o: LipsyncOptions = self.options
        self._stop.clear()
        if o.method != "energy":
            self._worker = threading.Thread(target=self._recognise, name=f"faced-phones-{self.name}",
                                            daemon=True)
            self._worker.start()
        if o.input == "none":
            self._set_state("ok", "no audio input (input = 'none'); listening for commands only")
            return
        if o.input == "file":
            from faced.devices.audio import FileInput
            try:
                FileInput(o.file, block=o.block).open()
            except DeviceError as err:
                self.count("input_errors")
                self._set_state("error", str(err))
                # keep a thread that retries: the file may appear later
        self._thread = threading.Thread(target=self._run, name=f"faced-lipsync-{self.name}", daemon=True)
        self._thread.start()

    def _close(self) -> None:
        self._stop.set()
        self._wake.set()
        for th in (self._thread, self._worker):
            if th is not None:
                th.join(3.0)
        self._thread = self._worker = None

    def _recognise(self) -> None:
        """The phone recogniser's thread: off the audio and tick threads.  It loads the
        decoder first (PocketSphinx holds the GIL for the ~0.3 s of the load: at start,
        not at the first words)."""
        if self._decoder is None and not self._decoder_error:
            try:
                from faced.devices.phonemes import load_decoder
                self._decoder = load_decoder("allphone")
            except DeviceError as err:
                self._decoder_error = str(err)          # LiveLipsync tries again and reports it
        while not self._stop.is_set():
            woke = self._wake.wait(0.5)
            self._wake.clear()
            live = self._live
            if live is None:
                continue
            try:
                n = live.recognise(force=not woke)    # a quiet input: what is left, after 0.5 s
                if n:
                    self.count("recogniser_batches")
                    self.count("recogniser_blocks", n)
            except Exception as err:  # noqa: BLE001 - reported; the energy layer carries on
                self.count("recogniser_errors")
                live.fallback = f"phone recogniser failed: {type(err).__name__}: {err}"

    def _take_decoder(self) -> Any:
        """The decoder the worker loaded at start, once (on the worker thread)."""
        dec, self._decoder = self._decoder, None
        return dec

    def _make_input(self) -> Any:
        from faced.devices import audio

        o: LipsyncOptions = self.options
        if o.input == "mic":
            self._input_desc = f"mic {o.device or 'default'}"
            return audio.MicrophoneInput(
                device=o.device or None, rate=o.rate or None, block=o.block, channels=o.channels,
                pulse_source=o.pulse_source or None, latency=o.latency,
                on_state=self._mic_state, on_count=self.count, clock=self.context.clock)
        if o.input == "file":
            self._input_desc = f"file {o.file}"
            return audio.FileInput(o.file, block=o.block, realtime=o.realtime, loop=o.loop,
                                   clock=self.context.clock).open()
        self._input_desc = f"stdin {o.pcm_format} {o.pcm_rate} Hz x{o.pcm_channels}"
        return audio.PcmStreamInput(None, rate=o.pcm_rate, channels=o.pcm_channels,
                                    sample_format=o.pcm_format, block=o.block, realtime=o.realtime,
                                    on_count=self.count, clock=self.context.clock)

    def _mic_state(self, state: str, message: str) -> None:
        self._set_state("ok" if state == "ok" else "waiting", message)

    def _run(self) -> None:
        o: LipsyncOptions = self.options
        while not self._stop.is_set():
            try:
                inp = self._make_input()
                if o.input != "mic":
                    self._set_state("ok", f"reading {self._input_desc}")
                for block in inp.blocks(self._stop):
                    self.feed(block.samples, block.rate, block.t)
                if self._stop.is_set():
                    return
                self._end_of_input()
                if o.input in ("file", "stdin"):
                    self._set_state("ok", f"{self._input_desc}: end of input")
                    return
            except DeviceError as err:
                self.count("input_errors")
                self._set_state("error", f"{err}; retrying in {o.retry_s:g} s")
            except Exception as err:  # noqa: BLE001 - reported; the daemon keeps publishing
                self.count("input_errors")
                self._set_state("error", f"{self._input_desc}: {type(err).__name__}: {err}; "
                                         f"retrying in {o.retry_s:g} s")
            if self._stop.wait(o.retry_s):
                return

    def _end_of_input(self) -> None:
        """The input ended: close the gate so the layer fades out."""
        with self._state_lock:
            a = self._audio
            was = a.voice
            a.voice = False
            held = a.held
        live = self._live
        mask = live.mask.copy() if live is not None else self.mapping.mask.copy()
        if was and held is not None:
            self._push(Sample(held, mask, self.context.clock(), 0.0,
                              {"shapes": dict(a.shapes), "voice": False, "via": "audio"}))

    # ---- the audio path (the seam: blocks in, samples out) ------------------------------
    def feed(self, samples: np.ndarray, rate: int, t: float) -> None:
        """Analyse one mono block captured at monotonic time ``t`` and push the result."""
        if samples.size == 0:
            return
        self.count("blocks")
        o: LipsyncOptions = self.options
        if o.analysis == "block":
            self._feed_block(samples, int(rate), t)
            return
        an = self._analyser
        if an is None or an.rate != float(rate):
            if an is not None:
                self.count("rate_changes")
            an = self._analyser = ls.LipsyncAnalyser(rate, self._params, self.options.gate)
            self._last_stats = ls.InputStats()
            with self._state_lock:
                self._audio.rate = int(rate)
        frames = an.feed(samples)
        self._count_stats(an.stats)
        if not frames:
            return
        f = frames[-1]
        shapes = f.shapes()
        values, mask = self.mapping.vector(f.kiss, f.lips_closed, f.jaw)
        with self._state_lock:
            a = self._audio
            a.voice, a.level_db, a.shapes = f.voice, f.level_db, shapes
            if f.voice:
                a.held = values
            held = a.held
        extra = {"shapes": shapes, "energies": [round(e, 4) for e in f.energies], "voice": f.voice,
                 "level_db": round(f.level_db, 1), "via": "audio", "capture_mono": t}
        if f.voice:
            self._push(Sample(values, mask, t, 1.0, extra))
        elif held is not None:
            self._push(Sample(held, mask, t, 0.0, extra))

    def _feed_block(self, samples: np.ndarray, rate: int, t: float) -> None:
        """Analyse the block at once (issue 11: one sample per block, any block size)."""
        o: LipsyncOptions = self.options
        live = self._live
        if live is None or live.rate != rate:
            if live is not None:
                self.count("rate_changes")
            rec = False if o.method == "energy" else None
            live = self._live = LiveLipsync(rate, o.live(), self._params, o.gate, self.mapping, rec,
                                            AdaptParams() if o.adapt else None, self._take_decoder)
            self._analyser = live.analyser
            self._last_stats = ls.InputStats()
            if self._pending_text is not None and live.uses_phones:
                live.set_text(self._pending_text)
                self._pending_text = None
            with self._state_lock:
                self._audio.rate = rate
        dropped = live.dropped_blocks
        f = live.feed(samples)
        if live.dropped_blocks != dropped:
            self.count("recogniser_dropped_blocks", live.dropped_blocks - dropped)
        try:
            self._publish_block(live, f, t)
        finally:
            if live.ready:              # after the push: the worker runs between blocks, once per batch
                self._wake.set()

    def _publish_block(self, live: LiveLipsync, f: ls.LipsyncFrame | None, t: float) -> None:
        self._count_stats(live.analyser.stats)
        out = live.output()
        if f is None or out is None:
            return
        shapes = f.shapes()
        with self._state_lock:
            a = self._audio
            a.voice, a.level_db, a.shapes = out.voice, f.level_db, shapes
            a.viseme, a.fallback = out.viseme, live.fallback
            if out.voice:
                a.held = out.values
            held = a.held
        extra = {"shapes": shapes, "energies": [round(e, 4) for e in f.energies], "voice": out.voice,
                 "level_db": round(f.level_db, 1), "via": "audio", "capture_mono": t,
                 "audio_delay_ms": round(live.delay_s * 1000.0, 1), "viseme": out.viseme,
                 "viseme_confidence": round(out.confidence, 3)}
        if out.voice:
            self._push(Sample(out.values, out.mask, t, 1.0, extra))
        elif held is not None:
            self._push(Sample(held, out.mask, t, 0.0, extra))

    def _count_stats(self, s: ls.InputStats) -> None:
        last = self._last_stats
        for name in ("bad_samples", "clipped_samples", "dc_windows"):
            d = getattr(s, name) - getattr(last, name)
            if d:
                self.count(name, d)
        self._last_stats = ls.InputStats(s.samples, s.bad_samples, s.clipped_samples, s.dc_windows,
                                         s.analyses)

    # ---- the tick ------------------------------------------------------------------------
    def _sample_at(self, now: float) -> Sample | None:
        with self._state_lock:
            cmd = self._cmd
        if cmd is not None and now <= cmd.until:
            return cmd.sample
        with self._lock:
            return self._latest

    def _health(self) -> dict[str, Any]:
        with self._state_lock:
            a = self._audio
            cmd = self._cmd
            out: dict[str, Any] = {"input": self._input_desc, "rate": a.rate, "voice": a.voice,
                   "level_db": round(a.level_db, 1), "lipsync": dict(a.shapes),
                   "command": cmd.via if cmd is not None and self.context.clock() <= cmd.until else None}
            live = self._live
            if live is not None and live.uses_phones:
                out["viseme"] = a.viseme
                out["phonemes"] = "ok" if not a.fallback else f"unavailable ({a.fallback}); energy layer only"
                if live.text_state:
                    out["text"] = dict(live.text_state)
        o: LipsyncOptions = self.options
        out["method"] = o.method
        out["audio_delay_ms"] = o.lookahead_ms if o.method != "energy" else 0.0
        p = self._params
        out["params"] = {"threshold": p.threshold, "smoothness": p.smoothness, "vocal_tract": p.vocal_tract}
        with self._lock:
            c = dict(self._counters)
        warnings = []
        if c.get("clipped_samples"):
            warnings.append(f"{c['clipped_samples']} samples at full scale (clipping): lower the input gain")
        if c.get("dc_windows"):
            warnings.append(f"DC offset (window mean beyond 0.05) in {c['dc_windows']} analysis windows: "
                            "removed before the analysis; check the microphone")
        if c.get("bad_samples"):
            warnings.append(f"{c['bad_samples']} NaN or infinite samples replaced by 0: "
                            "check pcm_format / the input's sample format")
        if c.get("partial_frame"):
            warnings.append("the PCM stream ended inside a frame: check pcm_format and pcm_channels")
        out["warnings"] = warnings
        return out


SOURCE = LipsyncSource
