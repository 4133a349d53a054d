"""Phones -> visemes tables and the coarticulation rules (pure code, hand-made phones)."""

from __future__ import annotations

import numpy as np
import pytest

from faced import channels
from faced.core import visemes as vz
from faced.core.lipsync_track import CoartParams, Phone, VisemeTrack, viseme_segments
from faced.errors import ConfigError

V = {v: i for i, v in enumerate(vz.OVR_VISEMES)}


def test_every_phone_has_a_viseme_in_each_set():
    for p in vz.PHONES:
        parts = vz.PHONE_VISEMES[p]
        assert parts and abs(sum(share for _, share in parts) - 1.0) < 1e-9
        assert all(v in vz.OVR_VISEMES for v, _ in parts)
        assert vz.PHONE_RHUBARB[p] in vz.RHUBARB_SHAPES
        assert vz.PHONE_VRM[p] in ("", "A", "I", "U", "E", "O")
    assert [vz.PHONE_RHUBARB[p] for p in ("P", "B", "M", "AA", "UW", "F", "L", "SIL")] == \
        ["A", "A", "A", "D", "F", "G", "H", "X"]
    assert vz.phone_visemes("ow1") == (("oh", 0.5), ("ou", 0.5))      # stress ignored, glide
    assert vz.phone_visemes("+NSN+") == (("sil", 1.0),)                 # noise is silence


def test_viseme_shapes_map_to_arkit_and_can_be_replaced():
    s = vz.VisemeShapes()
    pp = s.weights(np.eye(15)[V["PP"]])
    aa = s.weights(np.eye(15)[V["aa"]])
    ou = s.weights(np.eye(15)[V["ou"]])
    assert pp["mouthPressLeft"] > 0.5 and pp["jawOpen"] == 0.0
    assert aa["jawOpen"] > 0.5 and aa["mouthPressLeft"] == 0.0
    assert ou["mouthPucker"] > 0.5
    assert s.vectors(np.zeros(15)).max() == 0.0
    custom = vz.VisemeShapes({"aa": {"jawOpen": 0.3}})
    assert custom.weights(np.eye(15)[V["aa"]])["jawOpen"] == pytest.approx(0.3)
    with pytest.raises(ConfigError, match="visemes.zz"):
        vz.VisemeShapes({"zz": {"jawOpen": 1.0}})
    with pytest.raises(ConfigError, match="nope"):
        vz.VisemeShapes({"aa": {"nope": 1.0}})


def _track(phones, **kw):
    return VisemeTrack([Phone(p, a, b) for p, a, b in phones], CoartParams(**kw))


def test_neighbours_blend_and_rest_outside_speech():
    tr = _track([("SIL", 0, 0.2), ("AA", 0.2, 0.4), ("UW", 0.4, 0.6), ("SIL", 0.6, 1.0)], blend_ms=80,
                edge_closure_ms=0)
    m = tr.mix([0.1, 0.3, 0.4, 0.5, 0.9])
    assert m[0].max() == 0.0 and m[4].max() == 0.0             # rest before and after
    assert m[1, V["aa"]] == 1.0 and m[3, V["ou"]] == 1.0        # held in the middle
    assert m[2, V["aa"]] == pytest.approx(0.5) and m[2, V["ou"]] == pytest.approx(0.5)  # cross-fade
    t = np.linspace(0, 1, 501)
    w = tr.mix(t)
    assert np.all(np.abs(np.diff(w, axis=0)) < 0.05)             # smooth: no jumps at 2 ms steps
    assert np.all(w.sum(axis=1) <= 1.0 + 1e-9)


def test_lips_are_closed_through_a_bilabial_and_before_it():
    tr = _track([("AA", 0.0, 0.3), ("M", 0.3, 0.38), ("AA", 0.38, 0.7)], bilabial_lead_ms=20)
    m = tr.mix([0.28, 0.30, 0.34, 0.37])
    assert m[:, V["PP"]].min() == 1.0                             # closed 20 ms ahead and all through
    assert tr.mix([0.2])[0, V["aa"]] == 1.0


def test_no_one_frame_shapes():
    # a 20 ms "T" between vowels is absorbed; a 20 ms "P" is widened to bilabial_min_ms
    segs = viseme_segments([Phone("AA", 0, 0.2), Phone("T", 0.2, 0.22), Phone("IY", 0.22, 0.4)],
                           CoartParams(min_ms=45))
    assert [s.vis for s in segs] == ["aa", "ih"]
    segs = viseme_segments([Phone("AA", 0, 0.2), Phone("P", 0.2, 0.22), Phone("IY", 0.22, 0.4)],
                           CoartParams(bilabial_min_ms=60))
    pp = next(s for s in segs if s.vis == "PP")
    assert pp.end - pp.start == pytest.approx(0.06)
    assert all(s.end > s.start for s in segs)
    assert all(a.end <= b.start + 1e-9 for a, b in zip(segs, segs[1:]))


def test_a_short_silence_inside_speech_is_a_closure():
    phones = [("AA", 0, 0.2), ("SIL", 0.2, 0.28), ("AA", 0.28, 0.5)]
    closed = _track(phones, gap_closure=True).mix([0.24])[0]
    assert closed[V["PP"]] == 1.0
    open_ = _track(phones, gap_closure=False).mix([0.24])[0]
    assert open_[V["aa"]] == 1.0


def test_light_consonants_anticipate_the_next_vowel():
    tr = _track([("T", 0.0, 0.1), ("UW", 0.1, 0.3)], anticipation=0.4, blend_ms=0)
    m = tr.mix([0.05])[0]
    assert m[V["DD"]] == pytest.approx(0.6) and m[V["ou"]] == pytest.approx(0.4)


def test_empty_track_rests():
    tr = VisemeTrack([])
    assert tr.mix([0.0, 1.0]).max() == 0.0 and tr.end == 0.0
    assert set(tr.confidence([0.5])) == {0.0}


def test_track_feeds_arkit():
    tr = _track([("B", 0.0, 0.1), ("AA", 0.1, 0.3)])
    v = vz.VisemeShapes().vectors(tr.mix([0.05, 0.25]))
    j, p = channels.INDEX["jawOpen"], channels.INDEX["mouthPressLeft"]
    assert v[0, p] > 0.5 and v[0, j] == 0.0 and v[1, j] > 0.5 and v[1, p] == 0.0


def test_a_noise_symbol_rests_without_closures():
    """+SPN+ (a held vowel the recogniser cannot name) is a rest: no edge closures."""
    phones = [Phone("HH", 0.0, 0.1), Phone("EH", 0.1, 0.3), Phone("+SPN+", 0.3, 1.5), Phone("EH", 1.5, 1.7)]
    segs = viseme_segments(phones)
    assert [s.vis for s in segs] == ["kk", "E", "E"]
    track = VisemeTrack(phones)
    assert track.mix(np.linspace(0.35, 1.45, 30))[:, V["PP"]].max() == 0.0
    sil = [Phone("EH", 0.1, 0.3), Phone("SIL", 0.3, 1.5), Phone("EH", 1.5, 1.7)]
    assert VisemeTrack(sil).mix([0.34])[0, V["PP"]] > 0.5            # a real silence starts closed


def test_the_acoustic_closure_cue_follows_level_dips_inside_speech():
    from faced.core.lipsync_closure import ClosureParams, apply_closure, closure_cue, coart_for

    t = np.arange(0, 1.0, 0.01)
    level = np.full(t.size, -20.0)
    level[(t >= 0.40) & (t < 0.47)] = -45.0                  # a 70 ms stop closure
    level[(t >= 0.70) & (t < 0.80)] = -29.0                  # a weaker dip (a nasal)
    voice = t < 0.9
    cue = closure_cue(t, level, voice)
    assert cue[(t >= 0.41) & (t < 0.46)].min() == 1.0
    assert cue[(t >= 0.71) & (t < 0.79)] == pytest.approx(0.3)          # (9 - 6) / (16 - 6)
    assert cue[(t < 0.39) | ((t > 0.48) & (t < 0.69))].max() == 0.0     # vowels stay open
    assert cue[~voice].max() == 0.0                                      # no closure outside the gate
    assert closure_cue(t, level, voice, ClosureParams(enabled=False)).max() == 0.0
    mix = np.zeros((4, 15))
    mix[0, V["aa"]] = 1.0
    mix[1, V["ou"]] = 1.0
    mix[2, V["DD"]] = 1.0
    mix[3, V["PP"]] = 0.9
    out = apply_closure(mix, np.ones(4))
    assert out[0, V["PP"]] == pytest.approx(1.0) and out[0, V["aa"]] == pytest.approx(0.0)
    assert out[1, V["PP"]] == pytest.approx(1.0) and out[1, V["ou"]] == pytest.approx(1.0)  # rounding kept
    assert out[2, V["PP"]] == pytest.approx(0.5)                         # another consonant heard
    assert out[3, V["PP"]] == pytest.approx(1.0) and out[3].sum() == pytest.approx(1.0)
    assert np.array_equal(apply_closure(mix, np.zeros(4)), mix)
    c = coart_for(CoartParams(blend_ms=60.0), ClosureParams())
    assert not c.gap_closure and c.edge_closure_ms == 0.0 and c.blend_ms == 60.0
    assert coart_for(None, ClosureParams(enabled=False)).gap_closure
    with pytest.raises(ConfigError, match="full_db"):
        ClosureParams(start_db=10.0, full_db=8.0)


def test_the_jaw_closes_with_the_lips_even_where_rounding_carries_through():
    """`both`: while the lips close (PP), jawOpen goes to PP's own (0), not to the jaw of
    the rounded visemes the closure keeps ("m" of "moon"); the old rule kept the mix's
    jaw there, and the rounded vowels next to p/b/m opened them (session 10's jaw
    regression under noise)."""
    from faced.core.visemes import VisemeShapes, share_jaw

    shapes = VisemeShapes()
    mix = np.zeros((3, 15))
    mix[0, [V["PP"], V["oh"]]] = 1.0                     # closed lips, rounding carried through
    mix[1, V["aa"]] = 1.0                                # open vowel: the energy layer's jaw
    mix[2, [V["PP"], V["ou"]]] = [0.5, 0.5]
    vec = shapes.vectors(mix)
    assert vec[0, channels.INDEX["jawOpen"]] > 0.4      # the visemes alone would open the jaw
    out = share_jaw(vec, np.array([0.6, 0.6, 0.6]), mix, shapes.closed_jaw)
    jaw = out[:, channels.INDEX["jawOpen"]]
    assert shapes.closed_jaw == 0.0
    assert jaw[0] == pytest.approx(0.0) and jaw[1] == pytest.approx(0.6) and jaw[2] == pytest.approx(0.3)
    assert out[0, channels.INDEX["mouthPucker"]] == vec[0, channels.INDEX["mouthPucker"]]    # lips keep it
    assert VisemeShapes({"PP": {"jawOpen": 0.1}}).closed_jaw == pytest.approx(0.1)


def test_a_recognised_closure_on_a_vowel_nucleus_is_vetoed():
    """The recogniser's p/b/m where the level is at the local speech peak (a vowel's
    nucleus: "AE P" heard for the "a" of "meet at") is scaled by dip / veto_db; a real
    closure (a dip of 7 dB or more) keeps it, and the cue still closes the lips."""
    from faced.core.lipsync_closure import ClosureParams, apply_closure, closure_row, veto_factor

    p = ClosureParams()
    mix = np.zeros((4, 15))
    mix[:, V["PP"]] = 1.0
    dips = np.array([0.0, 2.0, 9.0, np.inf])
    assert veto_factor(dips, p) == pytest.approx([0.0, 0.5, 1.0, 1.0])
    cue = np.array([0.0, 0.0, 0.3, 0.0])
    out = apply_closure(mix, cue, p, dips)
    assert out[:, V["PP"]] == pytest.approx([0.0, 0.5, 1.0, 1.0])
    for i in range(4):
        assert closure_row(mix[i], float(cue[i]), p, float(dips[i])) == pytest.approx(out[i])
    assert apply_closure(mix, cue, ClosureParams(veto_db=0.0), dips)[:, V["PP"]] == pytest.approx(1.0)
    assert apply_closure(mix, cue, p)[:, V["PP"]] == pytest.approx(1.0)          # no dips given: no veto


def test_the_lips_close_before_voice_starts_after_a_pause():
    """Speech leaves from closed lips: 1 within onset_ms / 2 before each start of voice,
    0 at onset_ms; nothing while the voice is on or before a pause's end is near."""
    from faced.core.lipsync_closure import ClosureParams, onset_closure, onset_row

    t = np.arange(0, 1.0, 0.01)
    voice = (t >= 0.5) & (t < 0.8)
    on = onset_closure(t, voice, ClosureParams(onset_ms=80.0))
    assert on[(t >= 0.465) & (t < 0.5)] == pytest.approx(1.0)
    assert 0.0 < on[np.argmin(np.abs(t - 0.44))] < 1.0
    assert on[t < 0.415].max() == 0.0 and on[voice].max() == 0.0 and on[t >= 0.8].max() == 0.0
    assert onset_closure(t, voice, ClosureParams(onset_ms=0.0)).max() == 0.0
    row = np.zeros(15)
    assert onset_row(row, 0.0, 1.0)[V["PP"]] == 1.0 and onset_row(row, 1.0, 1.0)[V["PP"]] == 0.0
