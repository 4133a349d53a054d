"""Any voice: pitch and level adaptation of the energy analysis (pure code on made-up
harmonic signals, then espeak-ng's voice variants against their phoneme events)."""

from __future__ import annotations

import numpy as np
import pytest

from support.audio import synthesise_fresh
from bench.lipsync_accuracy import measures
from faced.core import lipsync as ls
from faced.core.lipsync_adapt import AdaptParams, VoiceAdapter, estimate_f0

RATE = 48000


def harmonic(f0: float, seconds: float = 0.0213, amp: float = 0.2) -> np.ndarray:
    t = np.arange(int(RATE * seconds)) / RATE
    return amp * sum(np.sin(2 * np.pi * f0 * k * t) / k for k in range(1, 8))


@pytest.mark.parametrize("f0", [90.0, 120.0, 210.0, 330.0])
def test_f0_of_a_window(f0):
    assert estimate_f0(harmonic(f0), RATE) == pytest.approx(f0, rel=0.03)


def test_noise_has_no_pitch():
    assert estimate_f0(np.random.default_rng(0).standard_normal(1024), RATE) is None
    assert estimate_f0(np.zeros(1024), RATE) is None


def test_a_higher_voice_moves_the_bands_and_a_quieter_one_the_threshold():
    p = AdaptParams(ref_f0=100.0, slope=0.2, ref_db=-35.0, max_shift=0.1)
    low, high = VoiceAdapter(RATE, 0.5, p), VoiceAdapter(RATE, 0.5, p)
    for _ in range(32):
        low.observe(harmonic(100.0), -35.0)
        high.observe(harmonic(200.0), -55.0)
    assert low.vocal_tract == pytest.approx(1.0, abs=0.02) and low.threshold == pytest.approx(0.5)
    assert high.vocal_tract == pytest.approx(1.2, abs=0.02)
    assert high.threshold == pytest.approx(0.6)                   # +20 dB needed, capped at +0.1


def test_espeak_voices_open_the_jaw_alike():
    """The f3 (female) variant moved the jaw far less than the male voice before."""
    text = "Father saw a hot dark car. Bob put a map by my bump. Papa paid. A tall man sang."
    mapping = ls.LipsyncMapping()
    for voice in ("en-us", "en-us+f3"):
        x, rate, truth = synthesise_fresh(text, voice, 175)
        out = {}
        for adapt in (None, AdaptParams()):
            an = ls.LipsyncAnalyser(rate, None, None, adapt)
            frames = [f for i in range(0, x.size, 1024) for f in an.feed(x[i:i + 1024])]
            w = [mapping.weights(f.kiss, f.lips_closed, f.jaw) if f.voice else {} for f in frames]
            out[adapt is not None] = measures(np.array([f.t for f in frames]), w, truth)["jaw"]
        assert out[True] > 0.85, (voice, out)
        if voice == "en-us+f3":
            assert out[True] > out[False] + 0.1, out


def test_the_adapter_samples_on_the_audio_clock_whatever_the_block_size():
    """One analysis per block: 256-sample blocks at 48 kHz analyse 188 times a second,
    512-sample blocks 94 times; the adapter takes the same voiced samples (60 a second,
    as the offline hop) from both, so it adapts over the same seconds of speech and
    spends no more F0 estimates on small blocks."""
    from scipy.signal import resample_poly

    x, rate, _ = synthesise_fresh("We need to see the three green trees. Who knew you would do it?", "en-us+f3", 175)
    y = resample_poly(x, RATE // 50, rate // 50)
    got = {}
    for block in (256, 512):
        an = ls.LipsyncAnalyser(RATE, None, None, AdaptParams())
        voiced = 0.0
        for i in range(0, y.size - block + 1, block):
            f = an.feed_block(y[i:i + block])
            voiced += block / RATE if f is not None and f.voice else 0.0
        assert an.adapter is not None
        got[block] = (an.adapter.samples, voiced, an.params.vocal_tract)
    (n256, v256, vt256), (n512, v512, vt512) = got[256], got[512]
    assert n256 == pytest.approx(60.0 * v256, rel=0.05) and n512 == pytest.approx(60.0 * v512, rel=0.05)
    assert n256 == pytest.approx(n512, rel=0.1)
    assert vt256 == pytest.approx(vt512, abs=0.04) and vt256 > 1.1          # a female voice
