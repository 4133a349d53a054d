"""The acoustic lip-rounding cue: on espeak-ng speech (its phoneme events are the truth)
and its fusion with the recognised visemes (pure code)."""

from __future__ import annotations

import numpy as np
import pytest

from bench._espeak import phoneme_class, synthesise
from faced.core.lipsync_round import RoundingCue, RoundParams, apply_rounding, rounding_db, rounding_row, \
    rounding_track
from faced.core.visemes import OVR_VISEMES
from faced.errors import ConfigError

V = {v: i for i, v in enumerate(OVR_VISEMES)}
TEXT = "Who knew you would do it too? We need to see the three green trees. Go home, Robert, to the pool."


@pytest.mark.parametrize("voice, vt", [("en-us", 1.0), ("en-us+f3", 1.2)])
def test_rounded_vowels_have_more_low_band_energy_than_spread_ones(voice, vt):
    x, rate, truth = synthesise(TEXT, voice, 175)
    mids = [(phoneme_class(n), 0.5 * (a + b)) for n, a, b in truth if phoneme_class(n) in ("rounded", "spread")]
    db = rounding_track(x, rate, np.array([t + 0.0125 for _, t in mids]), vt)   # windows centred on the middles
    rounded = [d for (c, _), d in zip(mids, db) if c == "rounded"]
    spread = [d for (c, _), d in zip(mids, db) if c == "spread"]
    assert len(rounded) > 5 and len(spread) > 5
    assert np.median(rounded) > np.median(spread) + 6.0, (np.median(rounded), np.median(spread))
    end = int(round((mids[0][1] + 0.0125) * rate))
    live = RoundingCue(rate)
    for i in range(0, end, 256):
        live.feed(x[i: min(i + 256, end)])
    assert live.db(vt) == pytest.approx(float(rounding_track(x, rate, np.array([end / rate]), vt)[0]), abs=1e-6)


def test_the_cue_moves_vowel_weight_between_spread_and_rounded_only():
    p = RoundParams(weight=0.6)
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
    assert p.cue([0.0, 14.0, 30.0]) == pytest.approx([0.0, 0.5, 1.0])
    assert p.applies(1.0) and not p.applies(1.2) and not RoundParams(enabled=False).applies(1.0)
    assert rounding_db(np.zeros(600), 24000)[0] == pytest.approx(0.0)           # silence: no evidence
    with pytest.raises(ConfigError, match="round_db"):
        RoundParams(spread_db=10.0, round_db=5.0)
