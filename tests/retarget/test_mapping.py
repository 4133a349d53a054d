"""AU -> ARKit mapping: the default table, TOML files per character, the sparse apply."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from faced import channels
from faced.errors import ConfigError
from faced.retarget import mapping
from faced.retarget.action_units import AU_INDEX, AU_KEYS

REPO = Path(__file__).resolve().parents[2]


def vec(**aus: float) -> np.ndarray:
    v = np.zeros(len(AU_KEYS))
    for k, x in aus.items():
        v[AU_INDEX[k]] = x
    return v


def test_default_toml_in_package_data_is_the_built_in_table() -> None:
    data = tomllib.loads((REPO / "faced" / "data" / "mappings" / "default.toml").read_text())
    m = mapping.Mapping.from_data(data)
    assert m.table == mapping.default_mapping().table and not any(m.bias.values())


def test_default_covers_the_briefs_pairs() -> None:
    c = mapping.default_mapping().compile()
    out = dict(zip(c.names, c.apply(vec(AU27=0.9, JAW=0.6, AU12L=0.3, AU2R=0.5, AU4L=0.7, AU43R=1.0, AU5L=0.4,
                                        MSL=0.5))))
    assert out["jawOpen"] == pytest.approx(0.6)
    assert out["mouthSmileLeft"] == pytest.approx(0.3) and out["mouthSmileRight"] == 0.0
    assert out["browOuterUpRight"] == pytest.approx(0.5) and out["browInnerUp"] == pytest.approx(0.25)
    assert out["browDownLeft"] == pytest.approx(0.7) and out["eyeBlinkRight"] == 1.0
    assert out["eyeWideLeft"] == pytest.approx(0.4)
    assert out["mouthLeft"] == pytest.approx(0.5) and out["mouthRight"] == 0.0
    # the paper's AU14 states read a symmetric smile as sideways on both corners: mouth
    # sideways comes from the lips' midline (MSL/MSR) instead; the legacy rows cancel AU14
    out = dict(zip(c.names, c.apply(vec(AU14L=0.4, AU14R=0.4, AU12L=0.5, AU12R=0.5))))
    assert out["mouthLeft"] == 0.0 and out["mouthRight"] == 0.0
    legacy = mapping.Mapping("legacy", {k: dict(v) for k, v in mapping.LEGACY_ROWS.items()}).compile()
    out = dict(zip(legacy.names, legacy.apply(vec(AU14L=0.4, AU14R=0.4))))
    assert out["mouthLeft"] == 0.0 and out["mouthRight"] == 0.0
    assert set(c.names) <= set(channels.ARKIT_NAMES)


def test_sparse_apply_equals_the_dense_matrix_and_clamps() -> None:
    rng = np.random.default_rng(0)
    m = mapping.Mapping("t", {"jawOpen": {"AU27": 0.8, "AU26": 0.5}, "mouthSmile_L": {"AU12L": 2.0},
                              "browInnerUp": {"AU1": 1.0, "AU4L": -0.5}}, {"eyeSquintLeft": 0.1})
    c = m.compile()
    # outputs come in canonical ARKit channel order (mouthSmile_L canonicalised)
    assert c.names == ("eyeSquintLeft", "jawOpen", "mouthSmileLeft", "browInnerUp")
    assert [channels.INDEX[n] for n in c.names] == sorted(channels.INDEX[n] for n in c.names)
    dense = c.dense()
    for _ in range(50):
        a = rng.uniform(0, 1, len(AU_KEYS))
        assert np.allclose(c.apply(a), np.clip(dense @ a + c.bias, 0, 1))
    out = dict(zip(c.names, c.apply(vec(AU12L=0.9, AU4L=1.0))))
    assert out["mouthSmileLeft"] == 1.0 and out["browInnerUp"] == 0.0 and out["eyeSquintLeft"] == pytest.approx(0.1)


def test_toml_round_trip(tmp_path) -> None:
    m = mapping.Mapping("hero", {"jawOpen": {"AU27": 0.75}, "mouthLeft": {"AU14L": 1.0, "AU14R": -1.0}},
                        {"eyeBlinkLeft": 0.05}, "a test character")
    p = tmp_path / "hero.toml"
    p.write_text(m.to_toml())
    back = mapping.read_mapping(p)
    assert back == m
    assert mapping.load_mapping(str(p)) == m


def test_names_are_found_in_xdg_config_then_configs(tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path))
    d = tmp_path / "faced" / "mappings"
    d.mkdir(parents=True)
    (d / "default.toml").write_text('name = "mine"\n[weights]\njawOpen = { AU27 = 0.5 }\n')
    assert mapping.load_mapping("default").name == "mine"
    (d / "default.toml").unlink()
    assert mapping.load_mapping("default").table == mapping.default_mapping().table
    with pytest.raises(ConfigError, match="mapping: got 'nobody'.*default"):
        mapping.load_mapping("nobody")


@pytest.mark.parametrize("text,match", [
    ('[weights]\njawOpen = { AU99 = 1.0 }', r"weights.jawOpen.AU99.*an AU key"),
    ('[weights]\nheadYaw = { AU27 = 1.0 }', r"weights.headYaw.*ARKit blendshape"),
    ('[weights]\njawOpen = { AU27 = "x" }', r"weights.jawOpen.AU27.*finite number"),
    ('[weights]\njawOpen = 1.0', r"weights.jawOpen.*a table"),
    ('colour = "red"\n[weights]\njawOpen = { AU27 = 1.0 }', r"colour.*known keys"),
    ('name = "x"', r"weights"),
    ('[weights\n', r"readable TOML"),
])
def test_bad_files_name_the_key_and_what_is_allowed(tmp_path, text, match) -> None:
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(ConfigError, match=match):
        mapping.read_mapping(p)


def test_missing_file_is_a_clear_error(tmp_path) -> None:
    with pytest.raises(ConfigError, match="existing mapping TOML"):
        mapping.read_mapping(tmp_path / "none.toml")
