"""Fusion as pure code with a fake clock: priorities, masks, additive mode, fades, staleness."""

import numpy as np
import pytest

from faced.channels import INDEX
from faced.core.frame import Sample
from faced.core.fusion import Fusion, Layer

J = INDEX["jawOpen"]
B = INDEX["eyeBlinkLeft"]
Y = INDEX["headYaw"]


def s(t, conf=1.0, **w):
    return Sample.from_weights(w, t, conf)


def run(fusion, t0, t1, dt, samples_fn):
    out = []
    t = t0
    while t <= t1 + 1e-9:
        out.append((t, fusion.step(t, samples_fn(t))))
        t += dt
    return out


def test_highest_priority_wins_per_channel():
    f = Fusion([Layer("low", priority=0, fade_ms=0), Layer("high", priority=10, fade_ms=0)])
    r = f.step(0.0, {"low": s(0.0, jawOpen=0.2, eyeBlinkLeft=0.7), "high": s(0.0, jawOpen=0.9)})
    assert r.values[J] == pytest.approx(0.9)
    assert r.values[B] == pytest.approx(0.7)  # high does not cover blink: low shows through
    assert r.drivers["jaw"] == "high"
    assert r.drivers["eyes"] == "low"
    assert r.drivers["brows"] is None


def test_config_order_does_not_matter_priority_does():
    a = Fusion([Layer("high", priority=10, fade_ms=0), Layer("low", priority=0, fade_ms=0)])
    r = a.step(0.0, {"low": s(0.0, jawOpen=0.2), "high": s(0.0, jawOpen=0.9)})
    assert r.values[J] == pytest.approx(0.9)


def test_mask_restricts_layer():
    f = Fusion([Layer("base", priority=0, fade_ms=0),
                Layer("lips", priority=5, fade_ms=0, mask=("mouth",))])
    r = f.step(0.0, {"base": s(0.0, jawOpen=0.3, mouthClose=0.1),
                     "lips": s(0.0, jawOpen=1.0, mouthClose=0.8)})
    assert r.values[J] == pytest.approx(0.3)  # jaw is not in the mouth region
    assert r.values[INDEX["mouthClose"]] == pytest.approx(0.8)
    assert r.drivers["mouth"] == "lips" and r.drivers["jaw"] == "base"


def test_additive_adds_and_clamps():
    f = Fusion([Layer("base", priority=0, fade_ms=0),
                Layer("add", priority=5, mode="additive", fade_ms=0)])
    r = f.step(0.0, {"base": s(0.0, jawOpen=0.7, eyeBlinkLeft=0.1), "add": s(0.0, jawOpen=0.6, eyeBlinkLeft=0.2)})
    assert r.values[J] == pytest.approx(1.0)  # clamped
    assert r.values[B] == pytest.approx(0.3)
    assert r.drivers["jaw"] == "base"  # additive never takes a region an override drives


def test_additive_weight_scales():
    f = Fusion([Layer("add", mode="additive", weight=0.5, fade_ms=0)])
    r = f.step(0.0, {"add": s(0.0, jawOpen=0.6)})
    assert r.values[J] == pytest.approx(0.3)
    assert r.drivers["jaw"] == "add"


def test_fade_in_is_linear_and_never_pops():
    f = Fusion([Layer("base", priority=0, fade_ms=0), Layer("top", priority=5, fade_ms=200)])
    seq = run(f, 0.0, 0.3, 0.01, lambda t: {"base": s(t, jawOpen=0.0), "top": s(t, jawOpen=1.0)})
    vals = np.array([r.values[J] for _, r in seq])
    assert vals[0] == pytest.approx(0.0)
    assert np.all(np.diff(vals) >= -1e-12)
    assert np.max(np.diff(vals)) <= 0.01 / 0.2 + 1e-9  # bounded step per tick
    idx = int(round(0.1 / 0.01))
    assert vals[idx] == pytest.approx(0.5, abs=1e-6)
    assert vals[-1] == pytest.approx(1.0)


def test_stale_source_fades_out_holding_last_values():
    f = Fusion([Layer("base", priority=0, fade_ms=0),
                Layer("cam", priority=5, fade_ms=100, stale_ms=50)])
    # cam delivers until t=0.2, then stops; base keeps delivering
    def samples(t):
        d = {"base": s(t, jawOpen=0.2)}
        if t <= 0.2 + 1e-9:
            d["cam"] = s(t, jawOpen=0.8)
        else:
            d["cam"] = s(0.2, jawOpen=0.8)  # the newest sample stays 0.2 old
        return d
    seq = dict((round(t, 3), r) for t, r in run(f, 0.0, 0.5, 0.01, samples))
    assert seq[0.2].values[J] == pytest.approx(0.8)
    assert seq[0.24].values[J] == pytest.approx(0.8)  # not stale yet (<= 50 ms)
    mid = seq[0.31].values[J]
    assert 0.2 < mid < 0.8  # fading, not snapping
    assert seq[0.4].values[J] == pytest.approx(0.2)
    assert seq[0.4].active["cam"] is False
    assert seq[0.4].drivers["jaw"] == "base"


def test_disabled_layer_fades_out_and_confidence_scales():
    f = Fusion([Layer("cam", fade_ms=0)])
    r = f.step(0.0, {"cam": s(0.0, conf=0.25, jawOpen=0.8)})
    assert r.values[J] == pytest.approx(0.2)
    assert r.alphas["cam"] == pytest.approx(0.25)
    f.update_layer("cam", enabled=False)
    r = f.step(0.01, {"cam": s(0.01, jawOpen=0.8)})
    assert r.values[J] == 0.0 and r.alphas["cam"] == 0.0


def test_update_keeps_fade_state_and_reorders():
    f = Fusion([Layer("a", priority=0, fade_ms=0), Layer("b", priority=5, fade_ms=0)])
    f.step(0.0, {"a": s(0.0, jawOpen=0.1), "b": s(0.0, jawOpen=0.9)})
    f.update_layer("a", priority=10)
    r = f.step(0.01, {"a": s(0.01, jawOpen=0.1), "b": s(0.01, jawOpen=0.9)})
    assert r.values[J] == pytest.approx(0.1)


def test_head_angles_are_not_clamped_to_unit_range():
    f = Fusion([Layer("h", fade_ms=0)])
    r = f.step(0.0, {"h": s(0.0, headYaw=-25.0)})
    assert r.values[Y] == pytest.approx(-25.0)
    assert r.covered[Y] and not r.covered[J]


def test_missing_sample_is_inactive():
    f = Fusion([Layer("x", fade_ms=0)])
    r = f.step(0.0, {})
    assert not r.covered.any() and r.alphas["x"] == 0.0
    assert all(v is None for v in r.drivers.values())


def test_bad_layers_are_rejected():
    with pytest.raises(ValueError, match="mode"):
        Layer("x", mode="blend")
    with pytest.raises(ValueError, match="weight"):
        Layer("x", weight=1.5)
    with pytest.raises(ValueError, match="duplicate"):
        Fusion([Layer("x"), Layer("x")])


def _reference_step(state, layers, now, samples):
    """The rules of faced/core/fusion.py spelled plainly, in the same float operations
    (override: ``out * (1 - w) + v * w`` with ``w = mask * a``, full strength copies;
    additive: ``clip(out + v * w)``), with no caching of any kind."""
    from faced import channels

    dt = 0.0 if state.get("now") is None else max(0.0, now - state["now"])
    state["now"] = now
    out = np.zeros(channels.N_CHANNELS)
    alphas, drivers_over, drivers_add = {}, {}, {}
    covered = np.zeros(channels.N_CHANNELS, dtype=bool)
    for _i, lay in sorted(enumerate(layers), key=lambda p: (p[1].priority, p[0])):
        held = state.setdefault(lay.name, {"a": 0.0, "v": np.zeros(channels.N_CHANNELS),
                                            "m": np.zeros(channels.N_CHANNELS, dtype=bool)})
        smp = samples.get(lay.name)
        active = lay.enabled and smp is not None and now - smp.t <= lay.stale_s
        target = 0.0
        if active:
            held["v"], held["m"] = smp.values, smp.mask
            conf = float(smp.confidence)
            target = lay.weight if conf >= 1.0 else lay.weight * conf if conf > 0.0 else 0.0
        a = held["a"]
        if lay.fade_s <= 0.0:
            a = target
        elif a < target:
            a = min(target, a + dt / lay.fade_s)
        elif a > target:
            a = max(target, a - dt / lay.fade_s)
        held["a"] = alphas[lay.name] = a
        m = lay.channel_mask & held["m"]
        if a <= 0.0 or not m.any():
            continue
        v = held["v"]
        if lay.mode == "override":
            if a >= 1.0:
                out = np.where(m, v, out)
            else:
                w = m.astype(float) * a
                out = out * (1.0 - w) + v * w
        else:
            out = np.clip(out + v * (m.astype(float) * a), channels.LOWER, channels.UPPER)
        covered |= m
        for r in {channels.REGION_NAMES[channels.REGION_OF[k]] for k in np.flatnonzero(m)}:
            (drivers_over if lay.mode == "override" else drivers_add)[r] = lay.name
    out = np.clip(out, channels.LOWER, channels.UPPER)
    drivers = {r: drivers_over.get(r, drivers_add.get(r)) for r in channels.REGION_NAMES}
    return out, covered, drivers, alphas


def test_fusion_is_bit_identical_to_the_plain_rules_over_random_steps():
    """Random stacks, samples (new arrays and reused ones, partial masks, confidences,
    stale and missing samples), fades and layer changes: the prepared fusion gives the
    same bits as the rules computed plainly, and its shared maps stay right."""
    from faced import channels

    rng = np.random.default_rng(11)
    regions = list(channels.REGION_NAMES)
    for stack in range(12):
        layers = [Layer(f"l{k}", priority=int(rng.integers(0, 4)), mode=str(rng.choice(["override", "additive"])),
                        weight=float(rng.choice([1.0, 0.9, 0.4])), fade_ms=float(rng.choice([0.0, 50.0, 250.0])),
                        stale_ms=200.0, mask=tuple(rng.choice(regions, int(rng.integers(1, 4)), replace=False)))
                  for k in range(5)]
        fusion, state = Fusion(layers), {}
        kept = {lay.name: None for lay in layers}
        now = 10.0
        for step in range(250):
            now += float(rng.choice([0.0, 1 / 60, 0.05, 0.3]))
            samples = {}
            for lay in layers:
                roll = rng.uniform()
                if roll < 0.15:
                    continue                                   # no sample
                if roll < 0.55 and kept[lay.name] is not None:
                    old = kept[lay.name]                       # the same arrays again
                    samples[lay.name] = Sample(old.values, old.mask, now if roll < 0.5 else old.t, old.confidence)
                    continue
                v = rng.uniform(0, 1, channels.N_CHANNELS)
                v[channels.HEAD_SLICE] = rng.uniform(-40, 40, 3)
                mask = rng.uniform(size=channels.N_CHANNELS) < 0.7
                t = now - float(rng.choice([0.0, 0.0, 0.1, 0.5]))    # some are stale
                samples[lay.name] = kept[lay.name] = Sample(v, mask, t, float(rng.choice([1.0, 0.6, 0.0, 1.3])))
            if step % 60 == 59:
                name = f"l{int(rng.integers(0, 5))}"
                changes = {"weight": float(rng.uniform(0.2, 1.0)), "priority": int(rng.integers(0, 4))}
                fusion.update_layer(name, **changes)
                layers = list(fusion.layers)
            got = fusion.step(now, samples)
            ref, covered, drivers, alphas = _reference_step(state, layers, now, samples)
            assert np.array_equal(got.values, ref), (stack, step)
            assert got.values.tobytes() == ref.tobytes(), (stack, step)   # -0.0 and all
            assert np.array_equal(got.covered, covered), (stack, step)
            assert got.alphas == alphas and got.drivers == drivers, (stack, step)
