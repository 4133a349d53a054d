"""idle, constant and external sources through their public interface, with a fake clock."""

import numpy as np
import pytest

from faced import channels
from faced.errors import ConfigError, ControlError
from faced.sources.base import SourceContext
from faced.sources.constant import ConstantOptions, ConstantSource
from faced.sources.external import ExternalSource
from faced.sources.idle import IdleOptions, IdleSource

BL = channels.INDEX["eyeBlinkLeft"]


class FakeClock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def blinks_over(src, seconds, rate=60.0):
    ts = np.arange(0, seconds, 1 / rate)
    vals = np.array([src.sample(t).values[BL] for t in ts])
    onsets = np.flatnonzero((vals[1:] > 0.5) & (vals[:-1] <= 0.5))
    return ts, vals, onsets


def test_idle_blinks_at_natural_random_intervals():
    clock = FakeClock()
    src = IdleSource("idle", IdleOptions(seed=7, double_blink_prob=0.0), SourceContext(clock=clock))
    src.start()
    ts, vals, onsets = blinks_over(src, 600.0)
    per_minute = len(onsets) / 10.0
    assert 10 <= per_minute <= 25  # spontaneous blinking is ~15-20 a minute
    gaps = np.diff(ts[onsets])
    assert gaps.min() >= 0.8  # interval_min_s
    assert np.std(gaps) > 0.5  # random, not a metronome
    assert 0.0 <= vals.min() and vals.max() == pytest.approx(1.0, abs=0.1)
    # a blink is short: closed (> 0.5) for well under half a second
    closed = (vals > 0.5).astype(int)
    runs = np.diff(np.flatnonzero(np.diff(np.concatenate([[0], closed, [0]]))))[::2]
    assert runs.max() / 60.0 < 0.3
    assert src.health()["blinks"] >= len(onsets)


def test_idle_is_reproducible_with_a_seed_and_can_be_turned_off():
    a = IdleSource("a", IdleOptions(seed=3), SourceContext(clock=FakeClock()))
    b = IdleSource("b", IdleOptions(seed=3), SourceContext(clock=FakeClock()))
    a.start(), b.start()
    for t in np.arange(0, 20, 1 / 60):
        assert np.array_equal(a.sample(t).values, b.sample(t).values)
    still = IdleSource("s", IdleOptions(blink=False, sway=False, breathing=False), SourceContext(clock=FakeClock()))
    still.start()
    s = still.sample(5.0)
    assert not s.mask.any()
    sway = IdleSource("w", IdleOptions(blink=False, breathing=False, sway_deg=2.0, seed=1),
                      SourceContext(clock=FakeClock()))
    sway.start()
    yaw = [sway.sample(t).values[channels.INDEX["headYaw"]] for t in np.arange(0, 60, 0.1)]
    assert 0.2 < np.ptp(yaw) <= 4.0
    assert np.max(np.abs(np.diff(yaw))) < 0.2  # smooth


def test_constant_source_sets_merges_replaces_and_validates():
    src = ConstantSource("c", ConstantOptions(weights={"jawOpen": 0.5}))
    src.start()
    s = src.sample(1.0)
    assert s.as_dict() == {"jawOpen": 0.5} and s.t == 1.0
    assert src.command("set", {"weights": {"eyeBlink_L": 1.0}}) == {"weights": {"jawOpen": 0.5, "eyeBlinkLeft": 1.0}}
    assert src.command("set", {"weights": {"headYaw": -30.0}, "replace": True}) == {"weights": {"headYaw": -30.0}}
    assert src.command("set", {"args": ["mouthClose", 0.25]})["weights"]["mouthClose"] == 0.25
    with pytest.raises(ControlError, match="jawOpen: got 2"):
        src.command("set", {"weights": {"jawOpen": 2}})
    with pytest.raises(ControlError, match="name/value pairs"):
        src.command("set", {"args": [1, 2, 3]})
    with pytest.raises(ControlError, match="has no command 'fly'"):
        src.command("fly", {})
    src.command("clear", {})
    assert src.sample(2.0) is None
    with pytest.raises(ConfigError, match="wings"):
        ConstantOptions(weights={"wings": 1.0})


def test_external_collects_until_apply_and_reports_unknown_names():
    src = ExternalSource("external")
    src.start()
    assert src.blend("jawOpen", 0.7, 1.0)
    assert src.blend("eyeBlink_R", 1.5, 1.0)  # clamped
    assert not src.blend("tail", 0.5, 1.0)
    assert src.sample(1.0) is None  # nothing until Apply
    src.apply(1.01)
    s = src.sample(1.02)
    assert s.as_dict() == {"jawOpen": pytest.approx(0.7), "eyeBlinkRight": 1.0}
    assert s.t == 1.01
    # head from a Unity-frame quaternion: yaw 20 degrees
    q = channels.gltf_to_unity_quat(channels.euler_to_quat(20, 0, 0))
    src.bone("Head", q, 2.0)
    src.bone("Hips", q, 2.0)  # not used
    src.apply(2.0)
    d = src.sample(2.0).as_dict()
    assert d["headYaw"] == pytest.approx(20.0) and d["jawOpen"] == pytest.approx(0.7)
    h = src.health()
    assert h["unknown_names"] == {"tail": 1} and h["counters"]["unknown_names"] == 1
