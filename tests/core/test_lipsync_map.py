"""Shapes -> ARKit (config-driven), shapes -> VRM A I U E O, OVR visemes -> ARKit."""

from __future__ import annotations

import numpy as np
import pytest

from faced import channels, profiles
from faced.core import lipsync as ls
from faced.errors import ConfigError


def test_default_mapping_drives_the_documented_channels():
    m = ls.LipsyncMapping()
    w = m.weights(kiss=0.0, lips_closed=0.0, jaw=0.25)
    assert w["jawOpen"] == pytest.approx(0.5) and w["mouthPucker"] == 0 and w["mouthClose"] == 0
    w = m.weights(kiss=1.0, lips_closed=0.0, jaw=0.0)
    assert w["mouthPucker"] == pytest.approx(0.5) and w["mouthFunnel"] == pytest.approx(0.3)
    w = m.weights(kiss=0.0, lips_closed=1.0, jaw=0.1)
    assert w["mouthPressLeft"] == pytest.approx(0.3) == w["mouthPressRight"]
    # mouthClose (0.5 * lipsClosed) is kept under jawOpen (0.2)
    assert w["mouthClose"] == pytest.approx(0.2)
    assert set(m.names) <= set(channels.REGIONS["mouth"] + channels.REGIONS["jaw"])


def test_mapping_from_config_and_its_vector():
    m = ls.LipsyncMapping({"jaw": {"jawOpen": 1.0, "mouthLowerDown_L": 0.5}, "kiss": {"mouthPucker": 2.0}},
                          close_within_jaw=False)
    values, mask = m.vector(0.8, 0.9, 0.4)
    assert mask.sum() == 3
    assert values[channels.INDEX["jawOpen"]] == pytest.approx(0.4)
    assert values[channels.INDEX["mouthLowerDownLeft"]] == pytest.approx(0.2)
    assert values[channels.INDEX["mouthPucker"]] == 1.0  # clamped
    assert not mask[channels.INDEX["mouthClose"]]


@pytest.mark.parametrize("table, match", [
    ({"smile": {"jawOpen": 1.0}}, "mapping.smile"),
    ({"jaw": {"notAChannel": 1.0}}, "mapping.jaw.notAChannel"),
    ({"jaw": {"headYaw": 1.0}}, "ARKit"),
    ({"jaw": {"jawOpen": "x"}}, "number"),
    ({"jaw": 1.0}, "table"),
])
def test_bad_mapping_names_the_key(table, match):
    with pytest.raises(ConfigError, match=match):
        ls.LipsyncMapping(table)


def test_vrm_visemes_from_shapes():
    assert ls.vrm_visemes(0, 0, 0) == {"A": 0, "I": 0, "U": 0, "E": 0, "O": 0}
    assert ls.vrm_visemes(0, 0, 1)["A"] == 1
    assert ls.vrm_visemes(1, 0, 1)["O"] == 1
    assert ls.vrm_visemes(1, 0, 0)["U"] == 1
    assert ls.vrm_visemes(0, 1, 0)["I"] == 1
    assert ls.vrm_visemes(0, 1, 1)["E"] == 1
    rng = np.random.default_rng(1)
    for k, c, j in rng.random((200, 3)):
        v = ls.vrm_visemes(k, c, j)
        assert list(v) == ["A", "I", "U", "E", "O"]
        assert sum(v.values()) <= 1 + 1e-9 and min(v.values()) >= 0


def test_arkit_mapping_through_the_vrm_profile_opens_a():
    w = ls.LipsyncMapping().weights(0.1, 0.0, 0.3)
    arkit = np.zeros(channels.N_ARKIT)
    for n, v in w.items():
        arkit[channels.INDEX[n]] = v
    out = dict(zip(profiles.VRM.outputs, profiles.VRM.apply(arkit)))
    assert out["A"] == pytest.approx(0.6)
    assert out["U"] > 0 and out["O"] > 0


def test_ovr_table_has_the_15_visemes_with_arkit_names():
    assert ls.OVR_VISEMES == ("sil", "PP", "FF", "TH", "DD", "kk", "CH", "SS", "nn", "RR",
                              "aa", "E", "ih", "oh", "ou")
    for name, shape in ls.OVR_SHAPES.items():
        for ch, v in shape.items():
            assert channels.canonical(ch) == ch and channels.INDEX[ch] < channels.N_ARKIT, (name, ch)
            assert 0 <= v <= 1
        assert shape.get("mouthClose", 0) <= shape.get("jawOpen", 0)
    assert ls.OVR_SHAPES["sil"] == {}
    # the open vowels open the jaw most; bilabials keep it shut; rounded vowels pucker
    jaw = {n: s.get("jawOpen", 0) for n, s in ls.OVR_SHAPES.items()}
    assert max(jaw, key=jaw.get) == "aa" and jaw["PP"] == 0
    assert ls.OVR_SHAPES["ou"]["mouthPucker"] > 0.5


def test_viseme_weights_blend_and_release():
    aa = ls.viseme_weights({"aa": 1.0})
    assert aa["jawOpen"] == pytest.approx(0.7) and aa["mouthPucker"] == 0  # every channel present
    half = ls.viseme_weights({"aa": 0.5, "ou": 0.5})
    assert half["jawOpen"] == pytest.approx(0.45) and half["mouthPucker"] == pytest.approx(0.4)
    assert set(ls.viseme_weights({"sil": 1.0}).values()) == {0.0}
    assert ls.viseme_weights({"AA": 1})["jawOpen"] == pytest.approx(0.7)  # case-insensitive
    with pytest.raises(ConfigError, match="OVRLipSync viseme"):
        ls.viseme_weights({"zz": 1.0})
    with pytest.raises(ConfigError, match="0 .. 1"):
        ls.viseme_weights({"aa": 2.0})
