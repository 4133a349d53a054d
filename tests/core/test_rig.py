"""Rigs: the shipped TOML files, the Sibson-weighted blend, editing, and clear errors."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from faced import channels
from faced.core.natural_neighbour import NaturalNeighbours
from faced.core.rig import PACKAGE_RIGS, Expression, load_rig, parse_rig, rig_names
from faced.errors import ConfigError



def test_shipped_rigs_are_package_data():
    assert {p.stem for p in PACKAGE_RIGS.glob("*.toml")} >= {"emotions", "chewing"}
    assert {"emotions", "chewing"} <= set(rig_names())


def test_emotions_rig_layout_follows_valence_arousal():
    rig = load_rig("emotions", method="exact")
    assert rig.rest == "neutral" and rig.rest_point() == (0.0, 0.0)
    pos = {e.name: e.position for e in rig.expressions}
    for name in ("happy", "surprised", "afraid", "angry", "disgusted", "sad", "bored", "tired", "relaxed", "excited"):
        assert name in pos
    assert pos["happy"][0] > 0.9 and pos["sad"][0] < 0 and pos["sad"][1] < 0
    assert pos["surprised"][1] > 0.9 and pos["angry"][0] < 0 < pos["angry"][1]
    for name, (x, y) in pos.items():  # everything but neutral on (about) the unit circle
        if name != "neutral":
            assert np.hypot(x, y) == pytest.approx(1.0, abs=0.05)
    # every weight is an ARKit channel, head and gaze untouched
    for e in rig.expressions:
        assert set(e.weights) <= set(channels.ARKIT_NAMES)
        assert not any(k.startswith("eyeLook") for k in e.weights)


def test_output_is_the_sibson_weighted_sum_of_the_expressions():
    rig = load_rig("emotions", method="exact")
    nn = NaturalNeighbours([e.position for e in rig.expressions])
    for x, y in [(0.4, 0.3), (-0.7, -0.2), (0.99, -0.99), (0.0, 0.0)]:
        values, w = rig.evaluate(x, y)
        expected_w = nn.weights(x, y)
        np.testing.assert_allclose(w, expected_w, atol=1e-12)
        expected = np.zeros(channels.N_CHANNELS)
        for wi, e in zip(expected_w, rig.expressions):
            for name, v in e.weights.items():
                expected[channels.INDEX[name]] += wi * v
        np.testing.assert_allclose(values, expected, atol=1e-12)
        assert sum(rig.influence(x, y).values()) == pytest.approx(1.0)
    # on an expression's site the face is exactly that expression
    happy = rig.expression("happy")
    values, _ = rig.evaluate(*happy.position)
    assert values[channels.INDEX["mouthSmileLeft"]] == pytest.approx(happy.weights["mouthSmileLeft"])
    assert np.all(values[: channels.N_ARKIT] >= 0) and np.all(values[: channels.N_ARKIT] <= 1)
    assert rig.mask[: channels.N_ARKIT].all() and not rig.mask[channels.N_ARKIT:].any()


def test_chewing_rig_has_the_four_jaw_extremes():
    rig = load_rig("chewing", method="exact")
    v, _ = rig.evaluate(0.0, -1.0)
    assert v[channels.INDEX["jawOpen"]] == pytest.approx(0.8)
    v, _ = rig.evaluate(-1.0, 0.0)
    assert v[channels.INDEX["jawLeft"]] == pytest.approx(1.0)
    v, _ = rig.evaluate(1.0, 0.0)
    assert v[channels.INDEX["jawRight"]] == pytest.approx(1.0)
    v, _ = rig.evaluate(0.0, 1.0)
    assert v[channels.INDEX["mouthPressLeft"]] == pytest.approx(0.7)


def test_editing_expressions_rebuilds_the_grid():
    rig = load_rig("chewing", method="grid", resolution=64)
    before = rig.influence(0.5, 0.5)
    rig.add(Expression("grin", (0.5, 0.5), {"mouthSmileLeft": 1.0, "mouthSmileRight": 1.0}))
    after = rig.influence(0.5, 0.5)
    assert "grin" not in before and after["grin"] == pytest.approx(1.0, abs=0.05)
    rig.move("grin", -0.5, 0.5)
    assert rig.influence(-0.5, 0.5)["grin"] == pytest.approx(1.0, abs=0.05)
    rig.remove("grin")
    assert rig.names == ["rest", "open", "clenched", "left", "right"]
    with pytest.raises(ConfigError, match="rest expression"):
        rig.remove("rest")
    with pytest.raises(ConfigError, match="a name not used yet"):
        rig.add(Expression("open", (0.3, 0.3), {}))
    with pytest.raises(ConfigError, match="coincide"):
        rig.add(Expression("again", (0.0, -1.0), {}))


# ---- errors name the file and the key ---------------------------------------------------

def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "bad.toml"
    p.write_text(text)
    return p


def _error(tmp_path, text) -> ConfigError:
    path = _write(tmp_path, text)
    with pytest.raises(ConfigError) as info:
        load_rig(str(path))
    assert str(path) in str(info.value)
    return info.value


def test_unknown_channel_names_the_file_and_key(tmp_path):
    err = _error(tmp_path, "[expressions.a]\nposition=[0,0]\nweights={mouthSmil=0.5}\n")
    assert err.path == "expressions.a.weights.mouthSmil"
    assert "ARKit blendshape" in err.allowed


def test_head_channels_are_not_rig_weights(tmp_path):
    err = _error(tmp_path, "[expressions.a]\nposition=[0,0]\nweights={headYaw=0.5}\n")
    assert err.path == "expressions.a.weights.headYaw"


def test_missing_weights_and_position(tmp_path):
    assert _error(tmp_path, "[expressions.a]\nposition=[0,0]\n").path == "expressions.a.weights"
    assert _error(tmp_path, "[expressions.a]\nweights={}\n").path == "expressions.a.position"
    assert _error(tmp_path, "[rig]\nname='x'\n").path == "expressions"


def test_weights_outside_unit_range(tmp_path):
    err = _error(tmp_path, "[expressions.a]\nposition=[0,0]\nweights={jawOpen=1.5}\n")
    assert err.path == "expressions.a.weights.jawOpen" and err.value == 1.5 and "0 .. 1" in err.allowed
    err = _error(tmp_path, "[expressions.a]\nposition=[0,0]\nweights={jawOpen=-0.1}\n")
    assert err.path == "expressions.a.weights.jawOpen"


def test_duplicate_positions(tmp_path):
    err = _error(tmp_path, "[expressions.a]\nposition=[0.5,0]\nweights={}\n"
                           "[expressions.b]\nposition=[0.5,0.0]\nweights={jawOpen=1}\n")
    assert err.path == "expressions.b.position" and "expressions.a" in err.allowed


def test_unknown_keys_positions_outside_and_bad_toml(tmp_path):
    assert _error(tmp_path, "[rig]\ncolour='red'\n[expressions.a]\nposition=[0,0]\nweights={}\n").path == "rig.colour"
    assert _error(tmp_path, "[expressions.a]\nposition=[0,0]\nweights={}\nsize=3\n").path == "expressions.a.size"
    assert _error(tmp_path, "[expressions.a]\nposition=[2,0]\nweights={}\n").path == "expressions.a.position"
    assert _error(tmp_path, "[rig]\nrest='nope'\n[expressions.a]\nposition=[0,0]\nweights={}\n").path == "rig.rest"
    assert _error(tmp_path, "[expressions.a\n").path == "<file>"


def test_unknown_rig_name_lists_the_known_ones():
    with pytest.raises(ConfigError, match="chewing, emotions"):
        load_rig("nosuchrig")


def test_rig_dirs_are_searched_first(tmp_path):
    (tmp_path / "mine.toml").write_text("[expressions.a]\nposition=[0,0]\nweights={jawOpen=0.5}\n")
    rig = load_rig("mine", extra_dirs=[tmp_path])
    assert rig.name == "mine" and rig.evaluate(0.3, 0.3)[0][channels.INDEX["jawOpen"]] == pytest.approx(0.5)
    data = tomllib.loads((PACKAGE_RIGS / "emotions.toml").read_text())
    assert parse_rig(data).name == "emotions"
