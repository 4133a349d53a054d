"""The ``lipsync`` source: the mouth from speech audio, or from a TTS engine's visemes.

Consumes audio blocks from one input (``input``: ``mic`` through PortAudio, ``file``
through libsndfile, ``stdin`` raw PCM, or ``none``) and runs the Llorach et al. 2016
analysis (:mod:`faced.core.lipsync`) on them; emits samples over the mouth and jaw
channels the ``mapping`` names.  While the voice gate is open the samples carry
confidence 1; when it closes the last shape is held with confidence 0, so the fusion
fades the mouth back to the layers below (webcam, rig) instead of snapping.

Also consumes commands (control endpoint, or OSC ``/faced/<name>/<command>``; see
protocol/osc-lipsync.md): ``viseme`` (an OVRLipSync viseme and weight), ``visemes``
(pairs), ``weights`` (ARKit name/value pairs), ``energies`` (band energies run through
the paper's formulas), ``shapes`` (kiss, lipsClosed, jaw), ``release`` and ``params``.
A command drives the mouth for ``command_hold_ms`` after it arrives, over the audio.

The microphone is opt-in: the embedded default is ``input = "none"``.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from faced import channels
from faced.core import lipsync as ls
from faced.core.frame import Sample
from faced.errors import ConfigError, ControlError, DeviceError
from faced.schema import opt
from faced.sources.base import Source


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

    def __post_init__(self) -> None:
        if self.input == "file" and not self.file:
            raise ConfigError("file", self.file, "a path to a WAV, FLAC or OGG file (input = 'file')")
        ls.LipsyncMapping(self.mapping, self.close_within_jaw)   # validates the names

    def params(self) -> ls.LipsyncParams:
        return ls.LipsyncParams(threshold=self.threshold, smoothness=self.smoothness,
                                vocal_tract=self.vocal_tract, analysis_rate=self.analysis_rate)


@dataclass
class _Command:
    sample: Sample
    via: str
    until: float


@dataclass
class _Audio:
    rate: int = 0
    voice: bool = False
    level_db: float = -200.0
    shapes: dict = field(default_factory=lambda: {"kiss": 0.0, "lipsClosed": 0.0, "jaw": 0.0})
    held: np.ndarray | None = None


class LipsyncSource(Source):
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
        self._input_desc = o.input
        self._last_stats = ls.InputStats()

    # ---- lifecycle ----------------------------------------------------------------------
    def _open(self) -> None:
        o: LipsyncOptions = self.options
        self._stop.clear()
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
        if self._thread is not None:
            self._thread.join(3.0)
            self._thread = None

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
        self._set_state("ok" if state == "ok" else "waiting", message)  # type: ignore[arg-type]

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
        if was and held is not None:
            self._push(Sample(held, self.mapping.mask.copy(), self.context.clock(), 0.0,
                              {"shapes": dict(a.shapes), "voice": False, "via": "audio"}))

    # ---- the audio path (the seam: blocks in, samples out) ------------------------------
    def feed(self, samples: np.ndarray, rate: int, t: float) -> None:
        """Analyse one mono block captured at monotonic time ``t`` and push the result."""
        if samples.size == 0:
            return
        self.count("blocks")
        an = self._analyser
        if an is None or an.rate != float(rate):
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
                 "level_db": round(f.level_db, 1), "via": "audio"}
        if f.voice:
            self._push(Sample(values, mask, t, 1.0, extra))
        elif held is not None:
            self._push(Sample(held, mask, t, 0.0, extra))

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
            out = {"input": self._input_desc, "rate": a.rate, "voice": a.voice,
                   "level_db": round(a.level_db, 1), "lipsync": dict(a.shapes),
                   "command": cmd.via if cmd is not None and self.context.clock() <= cmd.until else None}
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

    # ---- commands (TTS engines, other lip-sync tools) -----------------------------------
    COMMANDS = {"viseme": "one viseme (name, strength)", "visemes": "several visemes",
                "weights": "mouth weights", "energies": "band energies", "shapes": "the lip-sync shapes",
                "release": "give the mouth back to the analysis", "params": "change the analysis parameters"}

    def _command(self, name: str, args: dict[str, Any]) -> Any:
        handlers = {"viseme": self._cmd_viseme, "visemes": self._cmd_visemes, "weights": self._cmd_weights,
                    "energies": self._cmd_energies, "shapes": self._cmd_shapes,
                    "release": self._cmd_release, "params": self._cmd_params}
        short = name.split(".", 1)[1] if name.startswith(f"{self.kind}.") or name.startswith(f"{self.name}.") \
            else name
        handler = handlers.get(short)
        if handler is None:
            return super()._command(name, args)
        self.count("commands")
        try:
            return handler(args.get("args", []) if isinstance(args, dict) else [], args)
        except (ControlError, ConfigError) as err:
            self.count("bad_commands")
            raise ControlError(f"{self.name}.{short}: {err}") from err

    def _drive(self, weights: dict[str, float], via: str, shapes: dict | None = None) -> dict:
        now = self.context.clock()
        extra = {"via": via, "voice": True}
        if shapes is not None:
            extra["shapes"] = shapes
        sample = Sample.from_weights(weights, now, 1.0, extra)
        with self._state_lock:
            self._cmd = _Command(sample, via, now + self.options.command_hold_ms / 1000.0)
        return {"weights": {k: round(v, 4) for k, v in weights.items()}}

    def _cmd_viseme(self, pos: list, named: dict) -> dict:
        if pos:
            if not 1 <= len(pos) <= 2:
                raise ControlError(f"expected (s viseme, f weight), got {pos!r}")
            vis, w = pos[0], (pos[1] if len(pos) == 2 else 1.0)
        else:
            vis, w = named.get("viseme"), named.get("weight", 1.0)
        return self._drive(ls.viseme_weights({ls.ovr_viseme(vis): _unit(w, "weight")}), "viseme")

    def _cmd_visemes(self, pos: list, named: dict) -> dict:
        if pos:
            if len(pos) % 2 or not pos:
                raise ControlError(f"expected pairs (s viseme, f weight)..., got {pos!r}")
            mix = {ls.ovr_viseme(pos[i]): _unit(pos[i + 1], f"weight of {pos[i]}") for i in range(0, len(pos), 2)}
        else:
            raw = named.get("visemes")
            if not isinstance(raw, dict) or not raw:
                raise ControlError(f"expected visemes = {{name: weight}}, got {raw!r}")
            mix = {ls.ovr_viseme(k): _unit(v, f"weight of {k}") for k, v in raw.items()}
        return self._drive(ls.viseme_weights(mix), "visemes")

    def _cmd_weights(self, pos: list, named: dict) -> dict:
        if pos:
            if len(pos) % 2 or not pos:
                raise ControlError(f"expected pairs (s ARKit name, f value)..., got {pos!r}")
            items = [(pos[i], pos[i + 1]) for i in range(0, len(pos), 2)]
        else:
            raw = named.get("weights")
            if not isinstance(raw, dict) or not raw:
                raise ControlError(f"expected weights = {{ARKit name: value}}, got {raw!r}")
            items = list(raw.items())
        out = {}
        for n, v in items:
            canon = channels.canonical(n) if isinstance(n, str) else None
            if canon is None or channels.INDEX[canon] >= channels.N_ARKIT:
                raise ControlError(f"{n!r} is not an ARKit blendshape name (camelCase or _L/_R)")
            out[canon] = _unit(v, n)
        return self._drive(out, "weights")

    def _cmd_energies(self, pos: list, named: dict) -> dict:
        e = pos if pos else named.get("energies")
        if not isinstance(e, (list, tuple)) or len(e) not in (3, 4):
            raise ControlError(f"expected 3 band energies (500-700, 700-3000, 3000-6000 Hz) or 4 "
                               f"(with 0-500 Hz first), got {e!r}")
        vals = [_finite(v, f"energy {i}") for i, v in enumerate(e)]
        if len(vals) == 3:
            vals = [0.0] + vals
        kiss, lc, jaw = ls.lip_shapes(vals)
        return self._drive(self.mapping.weights(kiss, lc, jaw), "energies",
                           {"kiss": kiss, "lipsClosed": lc, "jaw": jaw})

    def _cmd_shapes(self, pos: list, named: dict) -> dict:
        if pos:
            if len(pos) != 3:
                raise ControlError(f"expected (f kiss, f lipsClosed, f jaw), got {pos!r}")
            k, c, j = pos
        else:
            k, c, j = named.get("kiss", 0.0), named.get("lipsClosed", 0.0), named.get("jaw", 0.0)
        k, c, j = _unit(k, "kiss"), _unit(c, "lipsClosed"), _unit(j, "jaw")
        return self._drive(self.mapping.weights(k, c, j), "shapes", {"kiss": k, "lipsClosed": c, "jaw": j})

    def _cmd_release(self, pos: list, named: dict) -> dict:
        with self._state_lock:
            had = self._cmd is not None
            self._cmd = None
        return {"released": had}

    def _cmd_params(self, pos: list, named: dict) -> dict:
        keys = ("threshold", "smoothness", "vocal_tract")
        if pos:
            if len(pos) > 3:
                raise ControlError(f"expected up to (f threshold, f smoothness, f vocal_tract), got {pos!r}")
            vals = dict(zip(keys, pos))
        else:
            unknown = [k for k in named if k not in keys]
            if unknown:
                raise ControlError(f"unknown parameter(s) {unknown}; allowed: {', '.join(keys)}")
            vals = {k: named[k] for k in keys if k in named}
        vals = {k: _finite(v, k) for k, v in vals.items()}
        self._params = ls.with_params(self._params, **vals)
        an = self._analyser
        if an is not None:
            an.set_params(**vals)
        return {k: getattr(self._params, k) for k in keys}


def _finite(v: Any, what: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
        raise ControlError(f"{what} must be a finite number, got {v!r}")
    return float(v)


def _unit(v: Any, what: str) -> float:
    f = _finite(v, what)
    if not 0.0 <= f <= 1.0:
        raise ControlError(f"{what} must be in 0 .. 1, got {v!r}")
    return f


SOURCE = LipsyncSource
