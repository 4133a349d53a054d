import numpy as np
import pytest

from faced import channels
from faced.errors import ConfigError


def test_layout():
    assert channels.N_ARKIT == 52 and channels.N_CHANNELS == 59
    assert len(set(channels.ARKIT_NAMES)) == 52
    assert sorted(sum(channels.REGIONS.values(), ())) == sorted(channels.CHANNEL_NAMES)


@pytest.mark.parametrize("raw,canon", [
    ("eyeBlink_L", "eyeBlinkLeft"), ("eyeBlink_R", "eyeBlinkRight"), ("EyeBlinkLeft", "eyeBlinkLeft"),
    ("mouthSmile_L", "mouthSmileLeft"), ("JAWOPEN", "jawOpen"), ("browOuterUp.R", "browOuterUpRight"),
    ("cheekSquint_L", "cheekSquintLeft"), ("headYaw", "headYaw"), ("jawOpen_L", None), ("wing", None),
])
def test_canonical(raw, canon):
    assert channels.canonical(raw) == canon


def test_mask_for_regions_channels_and_exclusions():
    m = channels.mask_for(["all", "!head", "!gaze"])
    assert m.sum() == 59 - 3 - 12
    m = channels.mask_for(["mouth", "jawOpen"])
    assert m[channels.INDEX["jawOpen"]] and not m[channels.INDEX["jawLeft"]]
    assert m.sum() == 24
    assert not channels.mask_for([]).any()
    with pytest.raises(ConfigError, match=r"mask\[1\]: got 'elbows'"):
        channels.mask_for(["mouth", "elbows"])


@pytest.mark.parametrize("ypr", [(10, 20, 30), (-40, 5, -12), (0, -60, 80), (170, 10, -175)])
def test_quaternion_roundtrip(ypr):
    assert np.allclose(channels.quat_to_euler(channels.euler_to_quat(*ypr)), ypr, atol=1e-9)


def test_quaternion_convention():
    # yaw +90: the face (+Z) turns to +X, the character's left
    q = channels.euler_to_quat(90, 0, 0)
    x, y, z, w = q
    # rotate +Z by q
    v = np.array([0, 0, 1.0])
    qv = np.array([x, y, z])
    rotated = v + 2 * np.cross(qv, np.cross(qv, v) + w * v)
    assert np.allclose(rotated, [1, 0, 0], atol=1e-12)
    # pitch +90 looks up (+Y)
    x, y, z, w = channels.euler_to_quat(0, 90, 0)
    qv = np.array([x, y, z])
    rotated = v + 2 * np.cross(qv, np.cross(qv, v) + w * v)
    assert np.allclose(rotated, [0, 1, 0], atol=1e-12)
    assert channels.gltf_to_unity_quat((0.1, 0.2, 0.3, 0.9)) == (0.1, -0.2, -0.3, 0.9)
