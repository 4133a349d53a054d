import numpy as np
import pytest

from faced import channels, profiles
from faced.errors import ConfigError


def arkit(**w):
    v = np.zeros(52)
    for k, x in w.items():
        v[channels.INDEX[k]] = x
    return v


def test_arkit_is_identity():
    v = np.linspace(0, 1, 52)
    assert profiles.ARKIT.apply(v) is v
    assert profiles.ARKIT.outputs == channels.ARKIT_NAMES


def test_vrm_presets():
    p = profiles.VRM
    out = dict(zip(p.outputs, p.apply(arkit(jawOpen=0.6, eyeBlinkLeft=1.0, mouthSmileLeft=1.0, mouthSmileRight=1.0))))
    assert out["A"] == pytest.approx(0.6) and out["Blink_L"] == 1.0 and out["Blink_R"] == 0.0
    assert out["Joy"] == pytest.approx(1.0)
    assert {"A", "I", "U", "E", "O", "Joy", "Angry", "Sorrow", "Fun", "LookUp", "LookDown",
            "LookLeft", "LookRight"} <= set(p.outputs)


def test_fuse_has_the_50_face_plus_shapes_and_combines():
    p = profiles.FUSE
    assert len(p.outputs) == 50
    out = dict(zip(p.outputs, p.apply(arkit(browOuterUpLeft=1.0, browInnerUp=1.0, jawOpen=1.0))))
    assert out["BrowsUp_Left"] == pytest.approx(1.0) and out["BrowsUp_Right"] == pytest.approx(0.3)
    assert out["Jaw_Down"] == 1.0 and out["MouthOpen"] == 0.5


def test_user_profile_file_and_errors(tmp_path):
    f = tmp_path / "c.toml"
    f.write_text('name = "c"\nprefix = "Facial_Blends."\n[shapes]\nOpen = { jawOpen = 1.0 }\n'
                 'Smile = { mouthSmile_L = 0.5, mouthSmile_R = 0.5 }\n')
    p = profiles.load(str(f))
    assert p.outputs == ("Facial_Blends.Open", "Facial_Blends.Smile")
    assert p.apply(arkit(mouthSmileLeft=1.0)).tolist() == [0.0, 0.5]
    assert profiles.load("example").name == "example"  # faced/data/characters/example.toml
    bad = tmp_path / "bad.toml"
    bad.write_text("[shapes]\nX = { elbow = 1.0 }\n")
    with pytest.raises(ConfigError, match=r"shapes.X.elbow: got 1.0; allowed: an ARKit blendshape name"):
        profiles.load(str(bad))
    bad.write_text("colour = 1\n[shapes]\nX = { jawOpen = 1.0 }\n")
    with pytest.raises(ConfigError, match="colour"):
        profiles.load(str(bad))
    with pytest.raises(ConfigError, match="arkit, arkit-pascal, example, fuse, vrm, vrm1"):
        profiles.load("nobody-has-this-profile")
