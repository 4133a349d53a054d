"""Speech-driven lip-sync: Llorach et al. 2016 ("Web-based live speech-driven lip-sync").

Pure module (numpy only): no threads, devices or clock.  It consumes mono audio blocks
(any float dtype, any length, values nominally in [-1, 1]) at a fixed sample rate and
emits, once per analysis hop, a :class:`LipsyncFrame`: the four band energies, the
paper's three mouth shapes (``kiss``, ``lipsClosed``, ``jaw``), the signal level and the
voice-activity gate's state.  Helpers map those shapes to ARKit channels
(:class:`LipsyncMapping`), to VRM A I U E O (:func:`vrm_visemes`), and Oculus
OVRLipSync's 15 visemes to ARKit weights (:data:`OVR_SHAPES`, :func:`viseme_weights`).

The analysis follows the Web Audio ``AnalyserNode`` the paper ran in the browser:

1. the newest ``N`` samples (``N = 1024`` at the reference rate) times a Blackman window
   ``w[n] = 0.42 - 0.5 cos(2 pi n / N) + 0.08 cos(4 pi n / N)``;
2. ``X[k] = |FFT(x w)[k]| / N``;
3. exponential smoothing over successive analyses,
   ``S[k] = tau S_prev[k] + (1 - tau) X[k]`` with ``tau`` the smoothness
   (``smoothingTimeConstant``);
4. ``dB[k] = 20 log10 S[k]``;
5. per bin ``v = max(0, threshold + (dB + 20) / 140)`` and band energy ``e[b]`` = mean of
   ``v`` over bins ``round(f_b N / fs) .. round(f_(b+1) N / fs) - 1`` for the edges
   ``[0, 500, 700, 3000, 6000] Hz`` times the vocal-tract factor;
6. ``kiss = clamp((0.5 - e[2]) * 2)``, times ``e[1] * 5`` when ``e[1] < 0.2``;
   ``lipsClosed = clamp(e[3] * 3)``; ``jaw = clamp(0.8 e[1] - 0.8 e[3])``.

Any sample rate: the FFT length is ``N = round(1024 * fs / reference_rate)`` so that the
window lasts as long (21.3 ms) and the bins are as wide (46.9 Hz) as the paper's
1024-point FFT at 48 kHz; the same sound then gives the same energies at 16, 22.05,
44.1 or 48 kHz (a sinusoid's magnitude is independent of ``N`` with the 1/N scaling,
and a noise's per-bin level depends only on the bin width).  ``reference_rate = 0``
keeps a literal 1024-point FFT at the input rate instead (what a browser does at
44.1 kHz).  Bands above the Nyquist frequency are cut there (empty bands count 0).

Any block size: samples go into a history buffer and one analysis runs every
``1 / analysis_rate`` seconds of audio (the browser analysed once per rendered frame,
60 per second), at exact sample positions, so results do not depend on how the audio
was cut into blocks.  ``smoothness`` keeps its meaning at 60 analyses per second; at
another rate ``tau = smoothness ** (60 / analysis_rate)`` (the same decay per second).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from faced.core.lipsync_adapt import AdaptParams, VoiceAdapter
from faced.core.lipsync_gate import GateParams, VoiceGate
from faced.core.lipsync_map import (
    DEFAULT_MAPPING,
    SHAPES,
    VRM_VISEMES,
    LipsyncMapping,
    vrm_visemes,
)
from faced.core.visemes import OVR_SHAPES, OVR_VISEMES, ovr_viseme, viseme_weights
from faced.errors import ConfigError
from faced.schema import opt

__all__ = [
    "BAND_EDGES_HZ", "DEFAULT_MAPPING", "FFT_SIZE", "OVR_SHAPES", "OVR_VISEMES", "SHAPES",
    "SMOOTHNESS_RATE", "VRM_VISEMES", "GateParams", "InputStats", "LipsyncAnalyser", "LipsyncFrame",
    "LipsyncMapping", "LipsyncParams", "VoiceGate", "band_bins", "band_energies", "level_db",
    "lip_shapes", "ovr_viseme", "to_mono", "viseme_weights", "vrm_visemes", "webaudio_blackman",
    "with_params",
]

#: The paper's band edges in Hz (before the vocal-tract factor).
BAND_EDGES_HZ: tuple[float, ...] = (0.0, 500.0, 700.0, 3000.0, 6000.0)
#: The paper's FFT length at the reference rate (Web Audio ``fftSize``).
FFT_SIZE = 1024
#: Analyses per second for which ``smoothness`` is defined (the browser's frame rate).
SMOOTHNESS_RATE = 60.0
_TINY = 1e-300


# ---------------------------------------------------------------------------------------
# Parameters
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class LipsyncParams:
    """The analysis parameters (the paper's three per-speaker ones plus rates)."""

    threshold: float = opt(0.5, "sensitivity: added to every bin before the band means (paper default 0.5)",
                           min=-1.0, max=2.0)
    smoothness: float = opt(0.6, "Web Audio smoothingTimeConstant at 60 analyses/s (paper default 0.6)",
                            min=0.0, max=0.99)
    vocal_tract: float = opt(1.0, "vocal-tract factor: band edges are multiplied by it (the paper's "
                             "'pitch'; >1 for shorter vocal tracts such as children's)", min=0.25, max=4.0)
    analysis_rate: float = opt(60.0, "analyses per second of audio (one output frame each)",
                               min=5.0, max=1000.0)
    reference_rate: int = opt(48000, "sample rate at which the FFT is exactly 1024 points; other rates "
                              "scale the FFT length to keep the window and bins; 0 = always 1024",
                              min=0, max=384000)
    remove_dc: bool = opt(True, "subtract each window's mean before the FFT (a deviation from the "
                          "paper; protects against microphones with a DC offset)")


def with_params(params: LipsyncParams, **changes: float | None) -> LipsyncParams:
    """``params`` with the given fields changed (None = keep), each checked against its
    documented range; ConfigError names the field, the value and the range."""
    fields = LipsyncParams.__dataclass_fields__
    out = {name: getattr(params, name) for name in fields}
    for name, v in changes.items():
        if v is None:
            continue
        meta = fields[name].metadata if name in fields else None
        if meta is None or "min" not in meta:
            raise ConfigError(name, v, "one of threshold, smoothness, vocal_tract, analysis_rate")
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not meta["min"] <= v <= meta["max"]:
            raise ConfigError(name, v, f"a number in {meta['min']} .. {meta['max']}")
        out[name] = float(v)
    return LipsyncParams(**out)


# ---------------------------------------------------------------------------------------
# The paper's formulas, as plain functions
# ---------------------------------------------------------------------------------------
def webaudio_blackman(n: int) -> np.ndarray:
    """The Web Audio AnalyserNode's Blackman window (alpha 0.16, periodic form)."""
    k = np.arange(n) * (2.0 * math.pi / n)
    w: np.ndarray = 0.42 - 0.5 * np.cos(k) + 0.08 * np.cos(2.0 * k)
    return w


def _round_half_up(x: float) -> int:
    return int(math.floor(x + 0.5))  # JavaScript Math.round


def band_bins(n_fft: int, rate: float, vocal_tract: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """(first, end) bin indices of the four bands: ``round(f * N / fs)``, cut at N/2."""
    half = n_fft // 2
    idx = [min(half, max(0, _round_half_up(f * vocal_tract * n_fft / rate))) for f in BAND_EDGES_HZ]
    return np.array(idx[:-1], dtype=np.intp), np.array(idx[1:], dtype=np.intp)


def band_energies(db: np.ndarray, first: np.ndarray, end: np.ndarray, threshold: float) -> np.ndarray:
    """Mean of ``max(0, threshold + (dB + 20) / 140)`` over each band (0 for an empty band)."""
    v = np.maximum(0.0, threshold + (db + 20.0) / 140.0)
    csum = np.concatenate(([0.0], np.cumsum(v)))
    count = end - first
    total = csum[end] - csum[first]
    e: np.ndarray = np.divide(total, count, out=np.zeros(len(first)), where=count > 0)
    return e


def lip_shapes(e: np.ndarray | list[float] | tuple[float, ...]) -> tuple[float, float, float]:
    """(kiss, lipsClosed, jaw) from the four band energies ``e[0..3]`` (e[0] is unused)."""
    e1, e2, e3 = float(e[1]), float(e[2]), float(e[3])
    kiss = (0.5 - e2) * 2.0
    if e1 < 0.2:
        kiss *= e1 * 5.0
    kiss = min(1.0, max(0.0, kiss))
    lips_closed = min(1.0, max(0.0, e3 * 3.0))
    jaw = min(1.0, max(0.0, e1 * 0.8 - e3 * 0.8))
    return kiss, lips_closed, jaw


def level_db(x: np.ndarray) -> float:
    """RMS level of ``x`` after removing its mean, in dBFS (-inf dB floors at -200)."""
    if x.size == 0:
        return -200.0
    d = x - x.mean()
    ms = float(np.dot(d, d)) / x.size
    return 10.0 * math.log10(ms) if ms > 1e-20 else -200.0


# ---------------------------------------------------------------------------------------
# Streaming analyser
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class LipsyncFrame:
    """One analysis: ``t`` = audio time (s) at the end of the window, counted from the
    first sample fed; ``energies`` the four band energies; the three shapes; ``level_db``
    the window's DC-free RMS (dBFS); ``voice`` the gate; ``clipped`` and ``dc`` flag the
    window (samples at full scale, mean beyond 0.05)."""

    t: float
    energies: tuple[float, float, float, float]
    kiss: float
    lips_closed: float
    jaw: float
    level_db: float
    voice: bool
    clipped: bool = False
    dc: bool = False

    def shapes(self) -> dict[str, float]:
        """``{"kiss", "lipsClosed", "jaw"}``."""
        return {"kiss": self.kiss, "lipsClosed": self.lips_closed, "jaw": self.jaw}


@dataclass
class InputStats:
    """What the analyser noticed about its input (counts of samples or windows)."""

    samples: int = 0
    bad_samples: int = 0       # NaN or infinite values (replaced by 0)
    clipped_samples: int = 0   # |x| >= 0.999
    dc_windows: int = 0        # windows whose mean exceeded 0.05 in magnitude
    analyses: int = 0
    extra: dict[str, object] = field(default_factory=dict)


class LipsyncAnalyser:
    """Streaming analysis: ``feed(block)`` -> the frames whose hop ended in that block.

    Consumes mono blocks at ``rate`` Hz (any length; multi-channel input must be mixed
    down by the caller, see :func:`to_mono`).  Emits :class:`LipsyncFrame` objects, one
    per ``1 / analysis_rate`` s of audio.  ``latest`` is the newest frame (or None).
    """

    def __init__(self, rate: float, params: LipsyncParams | None = None,
                 gate: GateParams | None = None, adapt: AdaptParams | None = None) -> None:
        if not (isinstance(rate, (int, float)) and 1000 <= rate <= 384000):
            raise ConfigError("rate", rate, "a sample rate in 1000 .. 384000 Hz")
        self.rate = float(rate)
        self.params = params or LipsyncParams()
        self.gate = VoiceGate(gate)
        p = self.params
        ref = p.reference_rate
        self.n_fft = FFT_SIZE if ref == 0 else max(16, _round_half_up(FFT_SIZE * self.rate / ref))
        self.window = webaudio_blackman(self.n_fft)
        self.first, self.end = band_bins(self.n_fft, self.rate, p.vocal_tract)
        self._prepare_bands()
        self.hop = self.rate / p.analysis_rate               # samples, may be fractional
        self.tau = p.smoothness ** (SMOOTHNESS_RATE / p.analysis_rate) if p.smoothness > 0 else 0.0
        self.stats = InputStats()
        self._adapt_params = adapt
        self.reset()

    def reset(self) -> None:
        """Forget all history (as if no audio had been fed)."""
        self._history = np.zeros(self.n_fft)
        self._smoothed = np.zeros(self.n_fft // 2)
        self._fed = 0                      # samples fed so far
        self._next = self.hop              # sample position of the next analysis
        self._frames = 0
        self.latest: LipsyncFrame | None = None
        self.gate.reset()
        a = self._adapt_params
        self.adapter = VoiceAdapter(self.rate, self.params.threshold, a) if a is not None else None

    def set_params(self, threshold: float | None = None, smoothness: float | None = None,
                   vocal_tract: float | None = None) -> None:
        """Change the per-speaker parameters live (keeps the smoothing state)."""
        self.params = p = with_params(self.params, threshold=threshold, smoothness=smoothness,
                                      vocal_tract=vocal_tract)
        if self.adapter is not None and threshold is not None:
            self.adapter.base = float(threshold)
        self.first, self.end = band_bins(self.n_fft, self.rate, p.vocal_tract)
        self._prepare_bands()
        self.tau = p.smoothness ** (SMOOTHNESS_RATE / p.analysis_rate) if p.smoothness > 0 else 0.0

    def analyse_window(self, x: np.ndarray, dt: float | None = None, t: float = 0.0) -> LipsyncFrame:
        """Analyse one window of exactly ``n_fft`` samples (advances smoothing and gate).

        The same arithmetic as :meth:`analyse_windows` on one row, without the batch
        overheads (the real-time path analyses one window per block)."""
        p = self.params
        n = self.n_fft
        x = np.asarray(x, dtype=np.float64)
        mean = float(x.mean())
        xw = (x - mean) * self.window if p.remove_dc else x * self.window
        mag = np.abs(np.fft.rfft(xw)[: n // 2])
        mag *= 1.0 / n
        s = self._smoothed
        s *= self.tau
        s += (1.0 - self.tau) * mag
        lo, hi = self._span
        e = np.zeros(4)
        if hi > lo and self._starts.size:
            db = 20.0 * np.log10(np.maximum(s[lo:hi], _TINY))
            v = np.maximum(0.0, p.threshold + (db + 20.0) / 140.0)
            e[self._nonempty] = np.add.reduceat(v, self._starts) / self._counts
        kiss, lips_closed, jaw = lip_shapes(e)
        ms = float(np.dot(x, x)) / n - mean * mean
        lvl = 10.0 * math.log10(ms) if ms > 1e-20 else -200.0
        dc = abs(mean) > 0.05
        voice = self.gate.update(lvl, dt if dt is not None else 1.0 / p.analysis_rate)
        if voice and self.adapter is not None:
            self._adapt(x, lvl, dt if dt is not None else 1.0 / p.analysis_rate)
        frame = LipsyncFrame(t, (float(e[0]), float(e[1]), float(e[2]), float(e[3])), kiss, lips_closed,
                             jaw, lvl, voice, bool(max(x.max(), -x.min()) >= 0.999), dc)
        self.stats.dc_windows += int(dc)
        self.stats.analyses += 1
        self.latest = frame
        return frame

    def analyse_windows(self, windows: np.ndarray, dt: float | None = None,
                        times: list[float] | None = None) -> list[LipsyncFrame]:
        """Analyse successive windows (shape ``(m, n_fft)``) in order: the FFTs, dB and band
        sums run on all of them at once, the smoothing and the gate frame by frame."""
        p = self.params
        n = self.n_fft
        m = windows.shape[0]
        times = times if times is not None else [0.0] * m
        step = dt if dt is not None else 1.0 / p.analysis_rate
        means = windows.mean(axis=1)
        xw = (windows - means[:, None]) * self.window if p.remove_dc else windows * self.window
        mags = np.abs(np.fft.rfft(xw, axis=1)[:, : n // 2])
        mags *= 1.0 / n
        # Exponential smoothing is a recurrence over frames; keep only the band bins.
        lo, hi = self._span
        s = self._smoothed
        tau = self.tau
        band_s = np.empty((m, hi - lo))
        for i in range(m):
            s *= tau
            s += (1.0 - tau) * mags[i]
            band_s[i] = s[lo:hi]
        e = np.zeros((m, 4))
        if hi > lo and self._starts.size:
            db = 20.0 * np.log10(np.maximum(band_s, _TINY))
            v = np.maximum(0.0, p.threshold + (db + 20.0) / 140.0)
            e[:, self._nonempty] = np.add.reduceat(v, self._starts, axis=1) / self._counts
        ms = np.array([float(np.dot(w, w)) for w in windows]) / n - means * means
        peaks = np.maximum(windows.max(axis=1), -windows.min(axis=1))
        out = []
        gate = self.gate
        for i in range(m):
            ei = e[i]
            kiss, lips_closed, jaw = lip_shapes(ei)
            msi = float(ms[i])
            lvl = 10.0 * math.log10(msi) if msi > 1e-20 else -200.0
            dc = abs(float(means[i])) > 0.05
            voice = gate.update(lvl, step)
            out.append(LipsyncFrame(times[i], (float(ei[0]), float(ei[1]), float(ei[2]), float(ei[3])),
                                    kiss, lips_closed, jaw, lvl, voice, bool(peaks[i] >= 0.999), dc))
            if voice and self.adapter is not None:      # applies from the next batch on
                self._adapt(windows[i], lvl, step)
        self.stats.dc_windows += int(np.count_nonzero(np.abs(means) > 0.05))
        self.stats.analyses += m
        if out:
            self.latest = out[-1]
        return out

    def _adapt(self, x: np.ndarray, lvl: float, dt: float) -> None:
        assert self.adapter is not None
        moved = self.adapter.observe(x, lvl, dt)
        if moved is not None:
            vt, th = moved
            self.params = p = with_params(self.params, threshold=th, vocal_tract=vt)
            self.first, self.end = band_bins(self.n_fft, self.rate, p.vocal_tract)
            self._prepare_bands()

    def _prepare_bands(self) -> None:
        first, end = self.first, self.end
        nonempty = end > first
        self._nonempty = nonempty
        self._counts = (end - first)[nonempty].astype(float)
        if nonempty.any():
            lo, hi = int(first[nonempty].min()), int(end[nonempty].max())
        else:
            lo = hi = 0
        self._span = (lo, hi)
        # Bands are contiguous, so reduceat over their starts sums each band.
        self._starts = (first[nonempty] - lo).astype(np.intp)

    def feed_block(self, block: np.ndarray) -> LipsyncFrame | None:
        """Append a mono block and analyse the window that ends with its last sample, at
        once (low latency: one analysis per block, whatever its length, instead of one
        per hop).  The same formulas; the smoothing and the gate advance by the block's
        duration (``tau = smoothness ** (60 dt)``), so blocks of 256 at 48 kHz and of
        1024 give the same time behaviour.  None for an empty block."""
        x = self._clean(block)
        if x.size == 0:
            return None
        n = self.n_fft
        buf = np.concatenate((self._history, x))
        self._history = buf[-n:].copy() if buf.size >= n else buf
        self._fed += x.size
        window = buf[-n:] if buf.size >= n else np.concatenate((np.zeros(n - buf.size), buf))
        dt = x.size / self.rate
        tau = self.params.smoothness ** (SMOOTHNESS_RATE * dt) if self.params.smoothness > 0 else 0.0
        keep, self.tau = self.tau, tau
        try:
            return self.analyse_window(window, dt, self._fed / self.rate)
        finally:
            self.tau = keep

    def _clean(self, block: np.ndarray) -> np.ndarray:
        x = np.asarray(block, dtype=np.float64).reshape(-1)
        finite = np.isfinite(x)
        if not finite.all():
            self.stats.bad_samples += int(x.size - finite.sum())
            x = np.where(finite, x, 0.0)
        self.stats.samples += x.size
        self.stats.clipped_samples += int(np.count_nonzero(np.abs(x) >= 0.999))
        return x

    def feed(self, block: np.ndarray) -> list[LipsyncFrame]:
        """Append a mono block; return the frames of every hop that ended inside it."""
        x = self._clean(block)
        if x.size == 0:
            return []
        n = self.n_fft
        buf = np.concatenate((self._history, x))
        start = self._fed                          # sample position of x[0]
        self._fed += x.size
        ends: list[int] = []
        while self._next <= self._fed:
            pos = int(math.floor(self._next + 1e-9))   # analysis window ends before sample `pos`
            ends.append(pos)
            self._frames += 1
            self._next = (self._frames + 1) * self.rate / self.params.analysis_rate
        out: list[LipsyncFrame] = []
        if ends:
            dt = 1.0 / self.params.analysis_rate
            # buf[pos - start : pos - start + n] is the window that ends before sample pos
            if len(ends) < 8:    # batching pays off only for many windows (offline)
                out = [self.analyse_window(buf[pos - start: pos - start + n], dt, pos / self.rate)
                       for pos in ends]
            else:
                local = np.array(ends) - start
                windows = np.lib.stride_tricks.sliding_window_view(buf, n)[local]
                out = self.analyse_windows(windows, dt, [pos / self.rate for pos in ends])
        self._history = buf[-n:].copy() if buf.size >= n else buf
        return out


def to_mono(block: np.ndarray) -> np.ndarray:
    """Mix a (frames,) or (frames, channels) block down to one channel (mean)."""
    a = np.asarray(block)
    if a.ndim == 1:
        return a
    if a.ndim == 2:
        return a.mean(axis=1) if a.shape[1] > 1 else a[:, 0]
    raise ConfigError("audio block", a.shape, "an array of shape (frames,) or (frames, channels)")
