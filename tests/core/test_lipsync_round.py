"""The acoustic lip-rounding cue: on espeak-ng speech (its phoneme events are the truth)
and its fusion with the recognised visemes (pure code)."""

from __future__ import annotations

import numpy as np
import pytest
import soundfile as sf

from bench._espeak import phoneme_class
from bench.lipsync_accuracy import measures
from faced.core.lipsync_round import RoundingCue, RoundParams, apply_rounding, formant_f2, formant_track, \
    nucleus_rounding, nucleus_row, rounding_hz, rounding_row, rounding_track
from faced.core.visemes import OVR_VISEMES
from faced.errors import ConfigError
from support.audio import synthesise_fresh

V = {v: i for i, v in enumerate(OVR_VISEMES)}
TEXT = "Who knew you would do it too? We need to see the three green trees. Go home, Robert, to the pool."
TEXT2 = "Ruth took a few good books to school. Pete and Eve eat green beans each week. Throw the ball to Paul."
#: spread vowels after labials, which PocketSphinx hears as UW ("said", "pen", "paper", "May")
LABIAL = ("Please keep the cheese in the freezer, she said. Put the pen by the paper bag. "
          "Papa moved to Boston in May. Who knew you would do it too? Go home, or row the boat slowly.")


@pytest.mark.parametrize("voice, vt", [("en-us", 1.0), ("en-us+f3", 1.2)])
def test_rounded_vowels_have_a_lower_spectral_centroid_than_spread_ones(voice, vt):
    x, rate, truth = synthesise_fresh(TEXT, voice, 175)
    mids = [(phoneme_class(n), 0.5 * (a + b)) for n, a, b in truth if phoneme_class(n) in ("rounded", "spread")]
    hz = rounding_track(x, rate, np.array([t + 0.0125 for _, t in mids]), vt)   # windows centred on the middles
    rounded = [h for (c, _), h in zip(mids, hz) if c == "rounded"]
    spread = [h for (c, _), h in zip(mids, hz) if c == "spread"]
    assert len(rounded) > 5 and len(spread) > 5
    assert np.median(rounded) < np.median(spread) - 150.0, (np.median(rounded), np.median(spread))
    cue = RoundParams().cue(hz)              # the default thresholds sit between the two
    assert np.median([c for (k, _), c in zip(mids, cue) if k == "rounded"]) > 0.6
    assert np.median([c for (k, _), c in zip(mids, cue) if k == "spread"]) < 0.3
    end = int(round((mids[0][1] + 0.0125) * rate))
    live = RoundingCue(rate)
    for i in range(0, end, 256):
        live.feed(x[i: min(i + 256, end)])
    assert live.hz(vt) == pytest.approx(float(rounding_track(x, rate, np.array([end / rate]), vt)[0]), abs=1e-6)


@pytest.mark.parametrize("voice, vt", [("en-us", 1.0), ("en-us+f3", 1.2)])
def test_rounded_vowels_have_a_lower_second_formant_than_spread_ones(voice, vt):
    """F2 by linear prediction below 4 kHz: about 1000 Hz on espeak-ng's rounded vowels,
    1800-2300 Hz on its spread ones (also for the female voice, scaled by its factor);
    the live cue's F2 is the offline track's."""
    x, rate, truth = synthesise_fresh(TEXT + " " + LABIAL, voice, 175)
    mids = [(phoneme_class(n), 0.5 * (a + b)) for n, a, b in truth if phoneme_class(n) in ("rounded", "spread")]
    f2 = formant_track(x, rate, np.array([t + 0.0125 for _, t in mids]), vt)
    rounded = [f for (c, _), f in zip(mids, f2) if c == "rounded"]
    spread = [f for (c, _), f in zip(mids, f2) if c == "spread"]
    assert len(rounded) > 10 and len(spread) > 10
    assert np.nanmedian(rounded) < 1200.0 < 1600.0 < np.nanmedian(spread), (np.nanmedian(rounded),
                                                                            np.nanmedian(spread))
    p = RoundParams()
    assert np.nanmean(p.cue(np.full(len(rounded), 1850.0), np.array(rounded))) > 0.55   # F2 outvotes a
    assert np.nanmean(p.cue(np.full(len(spread), 1850.0), np.array(spread))) < 0.35     # middling centroid
    end = int(round((mids[3][1] + 0.0125) * rate))
    live = RoundingCue(rate)
    for i in range(0, end, 256):
        live.feed(x[i: min(i + 256, end)])
    assert live.f2(vt) == pytest.approx(float(formant_track(x, rate, np.array([end / rate]), vt)[0]), abs=1e-3)
    assert np.isnan(formant_f2(np.zeros((1, 600)), 24000)[0])                      # silence: none


@pytest.mark.parametrize("voice, vt", [("en-us", 1.0), ("en-us+m3", 1.0), ("en-us+f3", 1.2)])
def test_the_e_of_said_and_pen_sounds_spread_with_the_formant(voice, vt):
    """The "e" of "said" and "pen" (which PocketSphinx hears as UW): its centroid sounds
    rounded (the session-10 cue, 0.76-1.0 on these voices), its F2 (~1800 Hz) spread;
    the cue with F2 says spread (0.23-0.30)."""
    x, rate, truth = synthesise_fresh(LABIAL, voice, 175)
    mids = np.array([0.5 * (a + b) + 0.0125 for i, (n, a, b) in enumerate(truth)
                     if n.strip("',") == "E" and i and truth[i - 1][0].strip("',") in ("s", "p")])
    assert mids.size == 2
    p = RoundParams()
    hz = rounding_track(x, rate, mids, vt)
    assert p.cue(hz).min() > 0.6                                      # the centroid alone: rounded
    assert p.cue(hz, formant_track(x, rate, mids, vt)).max() < 0.4   # with the formant: spread


@pytest.mark.parametrize("text", [TEXT, TEXT2])
def test_offline_rounding_of_the_female_voice(tmp_path, text):
    """espeak-ng's f3: the cue used to be off for it (the band ratio hurt it) and its
    rounding AUC was 0.81-0.95 on these phrases; the centroid and the missed-vowel rule
    give >= 0.93 (1.0 in most runs)."""
    from faced.offline.audio import process_audio

    x, rate, truth = synthesise_fresh(text, "en-us+f3", 175)
    pad = np.zeros(rate // 4, np.float32)
    path = tmp_path / "f3.wav"
    sf.write(path, np.concatenate((pad, x, pad)), rate, subtype="FLOAT")
    frames = list(process_audio(path, rate=60.0, method="both", digits=None))
    m = measures(np.array([f["t"] for f in frames]), [f["weights"] for f in frames],
                 [(n, a + 0.25, b + 0.25) for n, a, b in truth])
    assert m["round"] >= 0.93, m


def test_the_cue_moves_vowel_weight_between_spread_and_rounded_only():
    p = RoundParams(weight=0.6, certainty=0.0)
    mix = np.zeros((4, 15))
    mix[0, V["ih"]] = 1.0                                     # heard spread, sounds rounded
    mix[1, [V["ou"], V["E"]]] = 0.5
    mix[2, V["aa"]] = 1.0                                     # open vowel: left alone
    mix[3, V["PP"]] = 1.0                                     # closure: left alone
    out = apply_rounding(mix, np.array([1.0, 0.0, 1.0, 1.0]), p)
    assert out[0, V["ou"]] == pytest.approx(0.6) and out[0, V["ih"]] == pytest.approx(0.4)
    assert out[1, V["ou"]] == pytest.approx(0.2) and out[1, V["E"]] == pytest.approx(0.8)
    assert np.array_equal(out[2:], mix[2:])
    assert out.sum(axis=1) == pytest.approx(mix.sum(axis=1))
    for i in range(4):
        assert np.allclose(rounding_row(mix[i], [1.0, 0.0, 1.0, 1.0][i], p), out[i])
    assert np.array_equal(apply_rounding(mix, 1.0, RoundParams(enabled=False)), mix)
    assert p.cue([2000.0, 1850.0, 1700.0]) == pytest.approx([0.0, 0.5, 1.0])
    f = RoundParams(formant_share=0.7)                   # F2 1600 Hz and above: spread, 1200 and below: rounded
    assert f.cue([1850.0, 1850.0, 1850.0], [1000.0, 2000.0, np.nan]) == pytest.approx([0.85, 0.15, 0.5])
    assert f.cue1(1850.0, 1000.0) == pytest.approx(0.85) and f.cue1(1850.0, float("nan")) == pytest.approx(0.5)
    assert RoundParams(formant_share=0.0).cue([1850.0], [1000.0]) == pytest.approx([0.5])
    with pytest.raises(ConfigError, match="f2_round_hz"):
        RoundParams(f2_spread_hz=1200.0, f2_round_hz=1600.0)
    assert p.applies(1.2) and not RoundParams(enabled=False).applies(1.0)
    assert not RoundParams(max_vocal_tract=1.1).applies(1.2)
    band = rounding_hz(np.zeros(600), 24000)[0]                # silence: the middle, no evidence
    assert 1700.0 < band < 2000.0
    with pytest.raises(ConfigError, match="round_hz"):
        RoundParams(spread_hz=1500.0, round_hz=1800.0)


def test_a_cue_near_its_middle_defers_to_the_recogniser():
    mix = np.zeros(15)
    mix[V["ih"]] = 1.0
    sure, unsure = RoundParams(weight=0.6, certainty=1.0), RoundParams(weight=0.6, certainty=0.0)
    assert rounding_row(mix, 0.5, sure)[V["ou"]] == pytest.approx(0.0)     # no weight at the middle
    assert rounding_row(mix, 0.5, unsure)[V["ou"]] == pytest.approx(0.3)
    assert rounding_row(mix, 1.0, sure)[V["ou"]] == pytest.approx(0.6)     # a clear cue: the full weight
    assert np.allclose(apply_rounding(mix[None], 0.75, RoundParams(certainty=0.5))[0],
                       rounding_row(mix, 0.75, RoundParams(certainty=0.5)))


def test_a_loud_rounded_frame_without_a_recognised_vowel_puckers():
    p = RoundParams(nucleus_weight=1.0, nucleus_db=6.0)
    mix = np.zeros((6, 15))
    mix[1, V["nn"]] = 1.0                  # "l" where a rounded vowel sounds
    mix[2, V["nn"]] = 1.0
    mix[3, V["nn"]] = 1.0
    mix[4, V["PP"]] = 1.0                  # a closure: kept
    mix[5, V["ih"]] = 1.0                  # a vowel: apply_rounding's business, kept here
    cue = np.array([1.0, 1.0, 0.5, 1.0, 1.0, 1.0])
    dip = np.array([0.0, 3.0, 0.0, 6.0, 0.0, 0.0])
    out = nucleus_rounding(mix, cue, dip, p)
    assert out[0, V["ou"]] == pytest.approx(1.0)                           # a rest at the peak
    assert out[1, V["ou"]] == pytest.approx(0.5) and out[1, V["nn"]] == pytest.approx(0.5)
    assert np.array_equal(out[2], mix[2]) and np.array_equal(out[3], mix[3])   # unsure cue, too quiet
    assert np.array_equal(out[4:], mix[4:])
    assert (out.sum(axis=1) <= 1.0 + 1e-9).all()
    for i in range(6):
        assert np.allclose(nucleus_row(mix[i], float(cue[i]), float(dip[i]), p), out[i])
    assert np.array_equal(nucleus_rounding(mix, cue, np.full(6, np.inf), p), mix)   # outside speech
    assert np.array_equal(nucleus_rounding(mix, cue, dip, RoundParams(nucleus_weight=0.0)), mix)


def test_music_gets_no_missed_vowels(tmp_path):
    """Loud steady tones are as loud as the "speech" around them and sound low: the
    missed-vowel rule would pucker them (98 % of frames opened with `phonemes` on the
    benchmark's music when it ignored speech-likeness); it acts only where the voice rises
    and falls like speech, so on music the output is the same with and without it."""
    from faced.offline.audio import process_audio

    rate = 22050
    t = np.arange(rate * 3) / rate
    notes = 220.0 * 2 ** (np.random.default_rng(1).integers(0, 12, 12) / 12.0)
    f = np.repeat(notes, t.size // notes.size + 1)[: t.size]
    music = 0.3 * np.sin(2 * np.pi * np.cumsum(f) / rate) + 0.1 * np.sin(4 * np.pi * np.cumsum(f) / rate)
    path = tmp_path / "music.wav"
    sf.write(path, music.astype(np.float32), rate, subtype="FLOAT")
    runs = [list(process_audio(path, rate=60.0, method="phonemes", digits=None, rounding=RoundParams(nucleus_weight=w)))
            for w in (1.0, 0.0)]
    assert [fr["weights"] for fr in runs[0]] == [fr["weights"] for fr in runs[1]]
