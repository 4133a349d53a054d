"""The Llorach et al. 2016 analysis against an independent, literal reading of the paper
and the Web Audio AnalyserNode, on synthetic tones and on real (espeak-ng) speech."""

from __future__ import annotations

import math

import numpy as np
import pytest
import soundfile as sf

from faced.core import lipsync as ls


# ---- an independent reference: loops and an explicit DFT, no shared code ----------------
class Reference:
    """Web Audio AnalyserNode (fftSize 1024, Blackman, smoothingTimeConstant) + the paper."""

    def __init__(self, rate: float, threshold=0.5, smoothness=0.6, pitch=1.0, n=1024):
        self.rate, self.th, self.tau, self.n = rate, threshold, smoothness, n
        k = np.arange(n)
        a = 0.16
        self.w = (1 - a) / 2 - 0.5 * np.cos(2 * math.pi * k / n) + a / 2 * np.cos(4 * math.pi * k / n)
        kk = np.arange(n // 2)[:, None]
        self.dft = np.exp(-2j * math.pi * kk * k[None, :] / n)  # explicit DFT matrix
        self.prev = np.zeros(n // 2)
        self.edges = [f * pitch for f in (0, 500, 700, 3000, 6000)]

    def analyse(self, x):
        X = np.abs(self.dft @ (x * self.w)) / self.n
        self.prev = self.tau * self.prev + (1 - self.tau) * X
        with np.errstate(divide="ignore"):
            data = 20 * np.log10(self.prev)
        nfft = self.n // 2
        energy = []
        for b in range(4):
            i0 = math.floor(self.edges[b] * nfft / (self.rate / 2) + 0.5)
            i1 = math.floor(self.edges[b + 1] * nfft / (self.rate / 2) + 0.5)
            total = 0.0
            for i in range(i0, i1):
                v = self.th + (data[i] + 20) / 140
                total += v if v > 0 else 0
            energy.append(total / (i1 - i0))
        kiss = (0.5 - energy[2]) * 2
        if energy[1] < 0.2:
            kiss = kiss * (energy[1] * 5)
        kiss = max(0, min(kiss, 1))
        closed = max(0, min(energy[3] * 3, 1))
        jaw = max(0, min(energy[1] * 0.8 - energy[3] * 0.8, 1))
        return energy, (kiss, closed, jaw)


def tone(f, rate, seconds=0.5, amp=0.3):
    t = np.arange(int(rate * seconds)) / rate
    return amp * np.sin(2 * math.pi * f * t)


def run_both(x, rate, **kw):
    params = ls.LipsyncParams(remove_dc=False, **kw)
    an = ls.LipsyncAnalyser(rate, params)
    frames = an.feed(x)
    ref = Reference(rate, params.threshold, params.smoothness, params.vocal_tract)
    out = []
    for f in frames:
        pos = round(f.t * rate)
        win = np.zeros(1024)
        seg = x[max(0, pos - 1024):pos]
        win[1024 - seg.size:] = seg
        out.append((f, ref.analyse(win)))
    return out


# ---- the formulas ------------------------------------------------------------------------
def test_window_is_the_web_audio_blackman():
    w = ls.webaudio_blackman(1024)
    n = np.arange(1024)
    assert np.allclose(w, 0.42 - 0.5 * np.cos(2 * np.pi * n / 1024) + 0.08 * np.cos(4 * np.pi * n / 1024))
    assert w[0] == pytest.approx(0.0, abs=1e-12) and w[512] == pytest.approx(1.0)


def test_band_bins_follow_the_paper_rounding():
    # round(f * 512 / (fs / 2)) at 48 kHz: 0, 10.67 -> 11, 14.93 -> 15, 64, 128
    first, end = ls.band_bins(1024, 48000)
    assert first.tolist() == [0, 11, 15, 64] and end.tolist() == [11, 15, 64, 128]
    # 44.1 kHz, 1024 points (a browser at 44.1 kHz): 11.61 -> 12, 16.25 -> 16, 69.66 -> 70, 139.3 -> 139
    first, end = ls.band_bins(1024, 44100)
    assert first.tolist() == [0, 12, 16, 70] and end.tolist() == [12, 16, 70, 139]
    # the vocal-tract factor scales the edges
    first, end = ls.band_bins(1024, 48000, 1.5)
    assert end.tolist() == [16, 22, 96, 192]


@pytest.mark.parametrize("e, expected", [
    ((0, 0, 0, 0), (0, 0, 0)),
    ((0, 0.1, 0.1, 0.0), ((0.5 - 0.1) * 2 * 0.5, 0, 0.08)),    # e1 < 0.2 damps kiss
    ((0, 0.5, 0.1, 0.1), (0.8, 0.3, 0.8 * 0.5 - 0.8 * 0.1)),
    ((0.9, 1.0, 0.0, 0.5), (1.0, 1.0, 0.4)),                    # clamped
    ((0, 0.3, 0.8, 0.0), (0.0, 0.0, 0.24)),                     # kiss cannot go negative
])
def test_lip_shapes_are_the_paper_formulas(e, expected):
    assert ls.lip_shapes(e) == pytest.approx(expected)


@pytest.mark.parametrize("f", [250.0, 600.0, 1500.0, 4500.0])
def test_matches_the_reference_on_tones_in_each_band(f):
    x = tone(f, 48000)
    pairs = run_both(x, 48000)
    assert len(pairs) == 30
    for frame, (energy, shapes) in pairs:
        assert frame.energies == pytest.approx(energy, abs=1e-9)
        assert (frame.kiss, frame.lips_closed, frame.jaw) == pytest.approx(shapes, abs=1e-9)


def test_each_tone_lights_its_own_band():
    for f, band in ((250.0, 0), (600.0, 1), (1500.0, 2), (4500.0, 3)):
        an = ls.LipsyncAnalyser(48000)
        e = np.array(an.feed(tone(f, 48000))[-1].energies)
        assert int(np.argmax(e)) == band, (f, e)
        assert e[band] > 0.03
    # and the shapes follow: 600 Hz (band 1) opens the jaw and rounds (kiss, e2 ~ 0),
    # 4500 Hz (band 3) closes the lips, 1500 Hz (band 2, e1 = 0) gives nothing
    last = {f: ls.LipsyncAnalyser(48000).feed(tone(f, 48000))[-1] for f in (600.0, 1500.0, 4500.0)}
    assert last[600.0].jaw > 0.3 and last[600.0].kiss > 0.9 and last[600.0].lips_closed == 0
    assert last[4500.0].lips_closed > 0.05 and last[4500.0].jaw == 0
    assert last[1500.0].jaw == 0 and last[1500.0].kiss == 0


def test_matches_the_reference_on_speech(speech48):
    x, rate = sf.read(speech48, dtype="float64")
    pairs = run_both(x, rate)
    assert len(pairs) > 300
    worst = max(abs(a - b) for f, (energy, shapes) in pairs
                for a, b in zip((f.kiss, f.lips_closed, f.jaw, *f.energies), (*shapes, *energy)))
    assert worst < 1e-9
    # speech moves all three shapes
    jaws = [f.jaw for f, _ in pairs]
    assert max(jaws) > 0.15 and max(f.lips_closed for f, _ in pairs) > 0.3


def test_threshold_and_vocal_tract_parameters_match_the_reference():
    x = tone(650.0, 48000) + tone(3200.0, 48000, amp=0.05)
    for kw in ({"threshold": 0.7}, {"threshold": 0.3}, {"vocal_tract": 1.2}, {"smoothness": 0.9}):
        for frame, (energy, _shapes) in run_both(x, 48000, **kw):
            assert frame.energies == pytest.approx(energy, abs=1e-9), kw
    # a higher threshold raises the energies
    lo = ls.LipsyncAnalyser(48000, ls.LipsyncParams(threshold=0.4)).feed(x)[-1]
    hi = ls.LipsyncAnalyser(48000, ls.LipsyncParams(threshold=0.7)).feed(x)[-1]
    assert all(h > low for h, low in zip(hi.energies[1:], lo.energies[1:]))
    # a 740 Hz tone is in band 2 at factor 1, in band 1 (550 .. 770 Hz) at factor 1.1
    plain = ls.LipsyncAnalyser(48000).feed(tone(740.0, 48000))[-1]
    shifted = ls.LipsyncAnalyser(48000, ls.LipsyncParams(vocal_tract=1.1)).feed(tone(740.0, 48000))[-1]
    assert shifted.energies[1] > plain.energies[1] + 0.05
    assert shifted.jaw > plain.jaw


def test_smoothness_slows_the_response():
    x = np.concatenate([np.zeros(4800), tone(600.0, 48000, 0.3)])
    fast = [f.jaw for f in ls.LipsyncAnalyser(48000, ls.LipsyncParams(smoothness=0.0)).feed(x)]
    slow = [f.jaw for f in ls.LipsyncAnalyser(48000, ls.LipsyncParams(smoothness=0.9)).feed(x)]
    def settle(trace):
        return next(i for i, v in enumerate(trace) if v >= 0.97 * trace[-1])

    assert abs(fast[-1] - slow[-1]) < 0.01         # the same steady state
    assert settle(slow) >= settle(fast) + 5         # reached many frames later
    assert settle(fast) <= 6 + 2                    # once the window is full of tone


def test_smoothness_means_the_same_at_another_analysis_rate():
    # tau per analysis = smoothness ** (60 / rate): after 0.1 s of a step both have the same decay
    a60 = ls.LipsyncAnalyser(48000, ls.LipsyncParams(analysis_rate=60))
    a120 = ls.LipsyncAnalyser(48000, ls.LipsyncParams(analysis_rate=120))
    assert a120.tau == pytest.approx(math.sqrt(0.6))
    x = tone(600.0, 48000, 1.0)
    f60 = {round(f.t, 4): f for f in a60.feed(x)}
    f120 = {round(f.t, 4): f for f in a120.feed(x)}
    assert f60[0.5].jaw == pytest.approx(f120[0.5].jaw, abs=0.01)


# ---- sample rates and block sizes ----------------------------------------------------------
def test_same_tone_gives_the_same_energies_at_any_rate():
    results = {}
    for rate in (16000, 22050, 44100, 48000, 96000):
        an = ls.LipsyncAnalyser(rate)
        results[rate] = np.array(an.feed(tone(620.0, rate) + tone(1800.0, rate, amp=0.1)
                                         + tone(4000.0, rate, amp=0.05))[-1].energies)
    for rate, e in results.items():
        assert np.allclose(e, results[48000], atol=0.02), (rate, e, results[48000])


def test_speech_gives_consistent_shapes_at_any_rate(speech_wavs):
    traces = {}
    for rate, path in speech_wavs.items():
        x, fs = sf.read(path, dtype="float32")
        assert fs == rate
        frames = ls.LipsyncAnalyser(fs).feed(x)
        traces[rate] = np.array([[f.kiss, f.lips_closed, f.jaw] for f in frames])
    n = min(len(t) for t in traces.values())
    ref = traces[48000][:n]
    for rate, tr in traces.items():
        tr = tr[:n]
        # 16 kHz has no energy above 8 kHz and a resampled spectrum; still close frame by frame
        err = np.abs(tr - ref).mean(axis=0)
        assert (err < 0.04).all(), (rate, err)
        for k in range(3):
            assert np.corrcoef(tr[:, k], ref[:, k])[0, 1] > 0.9, (rate, k)


def test_literal_1024_point_mode_uses_1024_at_every_rate():
    an = ls.LipsyncAnalyser(44100, ls.LipsyncParams(reference_rate=0))
    assert an.n_fft == 1024
    assert ls.LipsyncAnalyser(16000).n_fft == 341 and ls.LipsyncAnalyser(48000).n_fft == 1024


@pytest.mark.parametrize("block", [1, 37, 256, 800, 1024, 4800, 48000])
def test_results_do_not_depend_on_block_size(speech48, block):
    x, rate = sf.read(speech48, dtype="float32")
    whole = ls.LipsyncAnalyser(rate).feed(x)
    an = ls.LipsyncAnalyser(rate)
    cut = []
    for i in range(0, x.size, block):
        cut += an.feed(x[i:i + block])
    assert [f.t for f in cut] == [f.t for f in whole]
    assert all(a == b for a, b in zip(cut, whole))


def test_one_analysis_per_hop_at_exact_positions():
    an = ls.LipsyncAnalyser(44100)
    frames = an.feed(np.zeros(44100))
    assert len(frames) == 60
    assert frames[0].t == pytest.approx(735 / 44100) and frames[-1].t == pytest.approx(1.0)


# ---- silence, noise, loud vowels -----------------------------------------------------------
def test_silence_gives_a_closed_still_mouth(silence48):
    x, rate = sf.read(silence48, dtype="float32")
    frames = ls.LipsyncAnalyser(rate).feed(x)
    assert len(frames) == 120
    assert all(f.kiss == 0 and f.lips_closed == 0 and f.jaw == 0 and not f.voice for f in frames)


def test_noise_floor_keeps_the_gate_closed_and_the_mouth_nearly_still(noise_floor48):
    x, rate = sf.read(noise_floor48, dtype="float32")
    frames = ls.LipsyncAnalyser(rate).feed(x)
    levels = [f.level_db for f in frames]
    assert -75 < np.median(levels) < -50
    assert not any(f.voice for f in frames)
    assert max(f.jaw for f in frames) < 0.02 and max(f.lips_closed for f in frames) < 0.1


def test_loud_vowel_opens_the_mouth(vowel48):
    x, rate = sf.read(vowel48, dtype="float32")
    frames = ls.LipsyncAnalyser(rate).feed(x)
    voiced = [f for f in frames if f.voice]
    assert len(voiced) > 20
    jaw = np.array([f.jaw for f in voiced])
    assert np.median(jaw) > 0.15
    weights = ls.LipsyncMapping().weights(voiced[len(voiced) // 2].kiss, voiced[len(voiced) // 2].lips_closed,
                                          voiced[len(voiced) // 2].jaw)
    assert weights["jawOpen"] > 0.3


# ---- the voice gate -----------------------------------------------------------------------
def test_gate_opens_on_speech_and_closes_between_sentences(two_sentences):
    x, rate = sf.read(two_sentences, dtype="float32")
    frames = ls.LipsyncAnalyser(rate).feed(x)
    voice = np.array([f.voice for f in frames])
    t = np.array([f.t for f in frames])
    # open during both sentences, closed in the middle of the 2 s gap and at the start
    opens = np.flatnonzero(np.diff(voice.astype(int)) == 1)
    closes = np.flatnonzero(np.diff(voice.astype(int)) == -1)
    assert len(opens) >= 2 and len(closes) >= 1
    assert not voice[t < 0.25].any()
    # somewhere in the gap the gate is closed for more than a second
    closed_runs = np.diff(np.flatnonzero(np.diff(np.concatenate(([1], voice.astype(int), [1])))))
    assert closed_runs.max() * (1 / 60) > 1.0


def test_gate_hysteresis_attack_and_hold():
    g = ls.VoiceGate(ls.GateParams(open_db=-40, close_db=-50, attack_ms=30, hold_ms=100, margin_db=0))
    dt = 0.01
    assert not g.update(-30, dt) and not g.update(-30, dt)   # 20 ms < attack
    assert g.update(-30, dt)                                 # 30 ms
    assert g.update(-45, dt)                                 # between the levels: stays open
    for _ in range(9):
        assert g.update(-60, dt)                             # hold 100 ms
    assert not g.update(-60, dt)
    assert not g.update(-45, dt)                             # between: stays closed


def test_gate_tracks_the_noise_floor():
    p = ls.GateParams(open_db=-60, close_db=-65, attack_ms=0, hold_ms=0, margin_db=12, floor_rise_db_s=1.5)
    g = ls.VoiceGate(p)
    assert g.update(-50, 0.01)       # a loud fan: opens at first (floor starts at -72)
    for _ in range(3000):            # 30 s of the same fan: the floor climbs to it, 1.5 dB/s
        g.update(-50, 0.01)
    assert g.floor_db == pytest.approx(-50, abs=0.01) and not g.open
    assert not g.update(-45, 0.01)   # 5 dB over the fan is not speech
    assert g.update(-30, 0.01)       # 20 dB over it is
    q = ls.VoiceGate(p)
    q.update(-70, 0.01)              # a quiet room: floor -70
    assert not q.update(-61, 0.01)   # above open_db but only 9 dB over the floor
    assert q.update(-55, 0.01)


def test_gate_params_are_checked():
    with pytest.raises(Exception, match="close_db"):
        ls.GateParams(open_db=-50, close_db=-40)


# ---- bad input -----------------------------------------------------------------------------
def test_dc_offset_is_flagged_and_does_not_move_the_mouth():
    x = tone(1500.0, 48000) * 0.01 + 0.3     # tiny tone on a large DC offset
    an = ls.LipsyncAnalyser(48000)
    frames = an.feed(x)
    assert an.stats.dc_windows == len(frames) and all(f.dc for f in frames)
    clean = ls.LipsyncAnalyser(48000).feed(tone(1500.0, 48000) * 0.01)
    assert frames[-1].energies == pytest.approx(clean[-1].energies, abs=1e-6)
    assert frames[-1].level_db == pytest.approx(clean[-1].level_db, abs=0.01)
    assert not frames[-1].voice


def test_clipping_is_counted_and_analysed(vowel48):
    x, rate = sf.read(vowel48, dtype="float32")
    loud = np.clip(x * 8.0, -1.0, 1.0)
    an = ls.LipsyncAnalyser(rate)
    frames = an.feed(loud)
    assert an.stats.clipped_samples > 1000 and any(f.clipped for f in frames)
    assert max(f.jaw for f in frames) > 0.15


def test_nan_and_inf_samples_are_replaced_and_counted():
    x = tone(600.0, 48000)
    x[100:110] = np.nan
    x[5000] = np.inf
    an = ls.LipsyncAnalyser(48000)
    frames = an.feed(x)
    assert an.stats.bad_samples == 11
    assert all(math.isfinite(f.jaw) and math.isfinite(f.level_db) for f in frames)


def test_bad_rate_is_a_clear_error():
    with pytest.raises(Exception, match="sample rate"):
        ls.LipsyncAnalyser(0)


def test_to_mono_mixes_channels():
    st = np.stack([np.ones(10), -np.ones(10) * 0.5], axis=1)
    assert np.allclose(ls.to_mono(st), 0.25)
    with pytest.raises(Exception, match="frames"):
        ls.to_mono(np.zeros((2, 2, 2)))


def test_live_parameter_change_is_validated():
    an = ls.LipsyncAnalyser(48000)
    an.set_params(threshold=0.6, vocal_tract=1.1)
    assert an.params.threshold == 0.6 and an.end[-1] == ls.band_bins(1024, 48000, 1.1)[1][-1]
    with pytest.raises(Exception, match="smoothness"):
        an.set_params(smoothness=1.5)
