"""Lip-sync from phones with the real PocketSphinx on real espeak-ng speech (its phoneme
events are the ground truth), the per-block analysis, the live path and its fallbacks."""

from __future__ import annotations

import subprocess
import sys
import time

import numpy as np
import pytest
import soundfile as sf
from scipy.signal import resample_poly

from bench.lipsync_accuracy import measures
from faced import channels, schema
from faced.core import lipsync as ls
from faced.sources.base import SourceContext
from faced.sources.lipsync import LipsyncOptions, LipsyncSource
from faced.sources._lipsync_live import LiveLipsync, LiveOptions
from support.audio import synthesise_fresh

TEXT = "Bob bought a map. We need these green trees. Who knew you would move the blue moon too?"
J = channels.INDEX["jawOpen"]


@pytest.fixture(scope="module")
def speech(tmp_path_factory):
    """Made in a fresh process (support.audio.synthesise_fresh): the same audio whatever
    tests ran earlier (the transcript test failed after other modules' synthesis)."""
    x, rate, truth = synthesise_fresh(TEXT, "en-us", 175)
    pad = np.zeros(rate // 4, np.float32)
    x = np.concatenate((pad, x, pad))
    return x, rate, [(n, a + 0.25, b + 0.25) for n, a, b in truth]


@pytest.fixture(scope="module")
def speech48(speech):
    x, rate, truth = speech
    return resample_poly(x, 48000 // 50, rate // 50).astype(np.float32), truth


def run_live(x, rate, method, block=256, text=None):
    ll = LiveLipsync(rate, LiveOptions(method=method))
    if text:
        ll.set_text(text)
    cols = np.flatnonzero(ll.mask)
    names = [channels.CHANNEL_NAMES[i] for i in cols]
    times, frames = [], []
    for i in range(0, x.size - block + 1, block):
        ll.feed(x[i:i + block])
        ll.recognise()
        out = ll.output()
        times.append((i + block) / rate)
        frames.append(dict(zip(names, map(float, out.values[cols]))))
    return ll, np.array(times), frames


def test_one_analysis_per_block_whatever_its_size(speech48):
    x, _ = speech48
    curves = {}
    for block in (256, 1024):
        an = ls.LipsyncAnalyser(48000)
        frames = [an.feed_block(x[i:i + block]) for i in range(0, x.size - block + 1, block)]
        assert all(f is not None for f in frames) and len(frames) == x.size // block
        assert frames[-1].t == pytest.approx((x.size // block) * block / 48000)
        curves[block] = np.array([f.jaw for f in frames])
    fine = curves[256][3::4][: curves[1024].size]          # the 256-block frame at each 1024 end
    assert np.corrcoef(fine, curves[1024][: fine.size])[0, 1] > 0.95


def test_live_visemes_close_the_lips_and_round_them(speech48):
    x, truth = speech48
    ll, t, frames = run_live(x, 48000, "both")
    assert ll.fallback == "" and ll.delay_s == pytest.approx(0.12)
    m = measures(t, frames, truth, ll.delay_s)
    energy = measures(*run_live(x, 48000, "energy")[1:], truth, 0.0)
    assert m["close"] > 0.85 and m["close"] > energy["close"] + 0.4, (m, energy)   # energy inverts it
    assert m["round"] > energy["round"] and m["jaw"] > 0.8, (m, energy)


def test_a_known_text_live_names_the_phones(speech48):
    """The text a TTS engine sends before speaking (`text` command): its phones are
    aligned to the recognised stream as it comes; the lips close more specifically on
    p/b/m (not on the other consonants) than with recognised phones alone."""
    x, truth = speech48
    ll, t, frames = run_live(x, 48000, "both", text=TEXT)
    st = ll.text_state
    assert st["phones"] > 40 and st["placed"] >= 0.9 * st["phones"], st
    assert st["unknown_words"] == []
    m = measures(t, frames, truth, ll.delay_s)
    rec = measures(*run_live(x, 48000, "both")[1:], truth, ll.delay_s)
    assert m["spec"] > rec["spec"] + 0.05, (m, rec)
    assert m["close"] > 0.8 and m["jaw"] > 0.85 and m["round"] > 0.8, (m, rec)


def test_offline_methods_and_transcript(speech, tmp_path):
    from faced.offline.audio import process_audio

    x, rate, truth = speech
    path = tmp_path / "speech.wav"
    sf.write(path, x, rate, subtype="FLOAT")
    rec = list(process_audio(path, method="phonemes", digits=None))
    stats: dict = {}
    text = list(process_audio(path, method="both", transcript=TEXT, digits=None, stats=stats))
    assert stats["notes"] == [], stats["notes"]       # the transcript was aligned, not recognised
    assert len(rec) == len(text) == len(list(process_audio(path)))
    for f in text:
        assert {"viseme", "rhubarb", "vrm", "weights", "voice", "lipsync"} <= set(f)
    assert {f["rhubarb"] for f in text} >= {"A", "X", "F"} and "PP" in {f["viseme"] for f in text}
    t = np.array([f["t"] for f in text])
    m = measures(t, [f["weights"] for f in text], truth)
    assert min(m["jaw"], m["close"], m["round"]) > 0.85, (m, stats)     # the text aligned to the audio
    assert text[0]["weights"]["jawOpen"] == 0.0 and text[-1]["viseme"] == "sil"


def test_words_outside_the_dictionary_get_espeak_pronunciations():
    from faced.devices.phonemes import PhoneRecogniser, espeak_phones

    assert espeak_phones("zorblax")[:3] == ["Z", "AO", "R"]
    text = "Bob bought a zorblax for Mom."
    x, rate, truth = synthesise_fresh(text, "en-us", 175)
    phones = PhoneRecogniser().align(x, rate, text)
    names = [p.phone for p in phones if p.phone != "SIL"]
    assert names[:3] == ["B", "AA", "B"] and "Z" in names and names[-2:] == ["AA", "M"]
    z = next(p for p in phones if p.phone == "Z")
    z_true = next(a for n, a, b in truth if n == "z")
    assert abs(z.start - z_true) < 0.06


def test_noise_and_music_leave_the_mouth_calm():
    rng = np.random.default_rng(3)
    rate = 48000
    t = np.arange(rate * 3) / rate
    notes = np.repeat(220.0 * 2 ** (rng.integers(0, 12, 12) / 12.0), t.size // 12 + 1)[: t.size]
    music = (0.3 * np.sin(2 * np.pi * np.cumsum(notes) / rate)).astype(np.float32)
    noise = (0.1 * rng.standard_normal(t.size)).astype(np.float32)
    for sig in (music, noise):
        _, _, frames = run_live(sig, rate, "both")
        assert np.mean([f["jawOpen"] > 0.1 for f in frames]) <= 0.05


def test_a_sustained_vowel_after_speech_holds_the_mouth_open(require_tool, tmp_path):
    """A phrase that ends on a held (sung) vowel: `both` keeps the mouth open through the
    vowel, live and offline, instead of fading once the level stops rising and falling."""
    espeak, sox = require_tool("espeak-ng"), require_tool("sox")
    for name, text in (("phrase", "Hey, look at me"), ("vowel", "aaaaaaah")):
        subprocess.run([espeak, "-a", "150", "-w", str(tmp_path / f"{name}.wav"), text], check=True, timeout=60)
    subprocess.run([sox, str(tmp_path / "vowel.wav"), str(tmp_path / "held.wav"), "tempo", "-s", "0.2"],
                   check=True, timeout=60)
    p, rate = sf.read(tmp_path / "phrase.wav", dtype="float32")
    v, _ = sf.read(tmp_path / "held.wav", dtype="float32")
    v = v[: np.flatnonzero(np.abs(v) > 0.01)[-1]]         # espeak-ng's trailing silence off
    assert v.size / rate > 1.8
    pad = np.zeros(rate // 2, np.float32)
    x = np.concatenate((pad, p, v, pad, pad, pad))
    path = tmp_path / "held-phrase.wav"
    sf.write(path, x, rate, subtype="FLOAT")
    lo, hi = (pad.size + p.size) / rate + 0.3, (pad.size + p.size + v.size) / rate - 0.3
    from faced.offline.audio import process_audio

    off = list(process_audio(path, method="both", digits=None))
    t = np.array([f["t"] for f in off])
    jaw = np.array([f["weights"]["jawOpen"] for f in off])
    held = (t >= lo) & (t <= hi)
    assert np.mean(jaw[held] > 0.1) >= 0.9, t[held][jaw[held] <= 0.1]
    x48 = resample_poly(x, 48000 // 50, rate // 50).astype(np.float32)
    ll, t, frames = run_live(x48, 48000, "both")
    shown = t - ll.delay_s
    jaw = np.array([f["jawOpen"] for f in frames])
    held = (shown >= lo) & (shown <= hi)
    assert np.mean(jaw[held] > 0.1) >= 0.9, jaw[held][::20]
    assert jaw[shown > hi + 0.8].max() == 0.0                # and it closes after the vowel


def test_a_recogniser_that_cannot_load_leaves_the_energy_layer():
    code = (
        "import sys\n"
        "class B:\n"
        "    def find_spec(self, n, p=None, t=None):\n"
        "        if n == 'pocketsphinx': raise ImportError('pocketsphinx is broken here')\n"
        "sys.meta_path.insert(0, B())\n"
        "import numpy as np\n"
        "from faced.sources._lipsync_live import LiveLipsync, LiveOptions\n"
        "ll = LiveLipsync(16000, LiveOptions(method='both'))\n"
        "t = np.arange(16000) / 16000\n"
        "x = 0.1 * sum(np.sin(2 * np.pi * 120 * k * t) / k for k in range(1, 30))\n"
        "for i in range(0, 16000, 512):\n"
        "    ll.feed(x[i:i + 512]); ll.recognise()\n"
        "o = ll.output()\n"
        f"print(repr(ll.fallback), o.voice, round(float(o.values[{J}]), 3), ll.delay_s)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    fallback, voice, jaw, _ = r.stdout.rsplit(" ", 3)
    assert "pocketsphinx is broken here" in fallback and voice == "True" and float(jaw) > 0.0


def test_the_source_runs_phones_off_the_audio_thread_and_survives_a_rate_change(speech48):
    x, _ = speech48
    o = schema.build(LipsyncOptions, {"method": "both"}, "sources.lipsync")
    src = LipsyncSource("lipsync", o, SourceContext(clock=time.monotonic))
    src.start()
    try:
        n = 0
        for i in range(0, 48000 * 2, 256):
            now = time.monotonic()
            src.feed(x[i:i + 256], 48000, now)
            s = src.sample(now)
            if s is not None:
                n += 1
                assert s.extra["capture_mono"] == now and s.extra["audio_delay_ms"] == 120.0
        assert n > 250                                   # one sample per block once voiced
        y = resample_poly(x[: 48000], 1, 3).astype(np.float32)
        for i in range(0, y.size, 256):
            src.feed(y[i:i + 256], 16000, time.monotonic())
        h = src.health()
        assert h["counters"]["rate_changes"] == 1 and h["rate"] == 16000
        deadline = time.monotonic() + 20
        while "viseme" not in h and time.monotonic() < deadline:
            time.sleep(0.05)
            h = src.health()
        d = h
        assert d["method"] == "both" and d["phonemes"] == "ok" and d["audio_delay_ms"] == 120.0
    finally:
        src.stop()


def test_the_recogniser_takes_the_audio_in_batches_woken_after_the_push(speech48):
    """The worker wakes once per batch (batch_ms, 20 ms: four 256-sample blocks at 48 kHz),
    not once per block, so the audio thread hands the GIL over a quarter as often; every
    block still reaches the recogniser (the tail after 0.5 s without a batch)."""
    from support.wait import until

    x, _ = speech48
    o = schema.build(LipsyncOptions, {"method": "both"}, "sources.lipsync")
    src = LipsyncSource("lipsync", o, SourceContext(clock=time.monotonic))
    src.start()
    try:
        fed = 0
        for i in range(0, 48000, 256):
            src.feed(x[i:i + 256], 48000, time.monotonic())
            fed += 1
            time.sleep(256 / 48000)                      # about the pace of a microphone
        assert until(lambda: src.health()["counters"].get("recogniser_blocks", 0) == fed, 10.0), \
            src.health()["counters"]
        c = src.health()["counters"]
        assert 1 <= c["recogniser_batches"] <= fed // 3, c
        assert c.get("recogniser_dropped_blocks", 0) == 0
    finally:
        src.stop()


@pytest.mark.parametrize("rate", [8000, 22050, 44100, 48000])
def test_the_streaming_resampler_matches_scipy_whatever_the_blocks(rate):
    from faced.devices.phonemes import Resampler

    t = np.arange(rate) / rate
    x = 0.5 * np.sin(2 * np.pi * 1000 * t) + 0.3 * np.sin(2 * np.pi * 3000 * t)
    outs = []
    for block in (256, 1000):
        r = Resampler(rate)
        outs.append(np.concatenate([r.feed(x[i:i + block]) for i in range(0, x.size, block)]))
    n = min(map(len, outs))
    assert n > 15900 and np.array_equal(outs[0][:n], outs[1][:n])
    ref = resample_poly(x, 16000 // np.gcd(rate, 16000), rate // np.gcd(rate, 16000))
    err = outs[0][100:n - 100] / 32767 - ref[100:n - 100]
    assert np.sqrt(np.mean(err ** 2)) < 2e-3


@pytest.mark.parametrize("voice", ["en-us", "en-us+f3"])
def test_a_phrase_that_starts_with_p_b_m_starts_with_closed_lips(tmp_path, voice):
    """The closure of a phrase-initial p/b is silent (the voice gate is shut, so the
    level-dip cue cannot see it and `both` rested the mouth there: 0 before session
    11): the onset closure closes the lips over the 80 ms before the voice starts,
    offline and live."""
    from bench.lipsync_accuracy import CLOSE
    from faced.offline.audio import process_audio

    text = "Bring the old rope home before the snow. Pete and Eve eat green beans each week. Bob bought a map."
    x, rate, truth = synthesise_fresh(text, voice, 175)
    pad = np.zeros(rate // 4, np.float32)
    y = np.concatenate((pad, x, pad))
    tr = [(n, a + 0.25, b + 0.25) for n, a, b in truth]
    first = [tr[i] for i in range(len(tr)) if tr[i][0].strip("',") in ("p", "b", "m")
             and (i == 0 or tr[i - 1][0].strip() in ("_", "_:", "_!"))]
    assert len(first) == 3                                   # Bring, Pete, Bob
    sf.write(tmp_path / "s.wav", y, rate, subtype="FLOAT")
    frames = list(process_audio(tmp_path / "s.wav", rate=60.0, method="both", digits=None))
    t = np.array([f["t"] for f in frames])
    c = np.array([sum(f["weights"].get(k, 0.0) for k in CLOSE) for f in frames])
    y48 = resample_poly(y, 48000 // 50, rate // 50).astype(np.float32)
    ll, tl, fl = run_live(y48, 48000, "both")
    tl = tl - ll.delay_s
    cl = np.array([sum(f.get(k, 0.0) for k in CLOSE) for f in fl])
    for n, a, b in first:
        q0, q1 = a + 0.25 * (b - a), b - 0.25 * (b - a)
        assert c[(t >= q0) & (t <= q1)].mean() > 0.8, (n, a)          # PP: press 1.2 + roll 0.5 = 1.7
        assert cl[(tl >= q0) & (tl <= q1)].mean() > 0.8, (n, a)
