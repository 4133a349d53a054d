"""The whole Retargeter on landmark tracks built from real faces: calibration, weights,
smoothing and fades, bad input, neutral files, mirroring, head offsets and limits.

The deformations here are made in the image plane of photos whose heads are turned, so
these tests measure in 2D (``compensate_rotation`` off); rotation compensation is tested
with faces deformed and turned in 3D in test_pose.py."""

from __future__ import annotations

import math

import numpy as np
import pytest

from faced import channels
from faced.retarget.options import FilterOptions, NeutralOptions, PoseOptions
from faced.retarget.pipeline import Retargeter, mirror_landmarks
from faced.retarget.types import PAPER_AU_KEYS, Landmarks

RATE = 30.0


@pytest.fixture
def geo(geo):
    from types import SimpleNamespace
    base = geo.options
    return SimpleNamespace(**{**vars(geo), "options": lambda **kw: base(**{"compensate_rotation": False, **kw})})


def size_of(p):
    return (int(p[:, 0].max() * 1.3) + 10, int(p[:, 1].max() * 1.3) + 10)


def opened(face, geo, frac):
    cur = face.copy()
    cur[[5, 6, 7, 8, 9, 10, 11, 55, 56, 57, 58, 59, 65, 66, 67]] += frac * geo.fapu(face)["MSN"] * geo.down(face)
    return cur


def jaw_of(face, geo, frac):
    """jawOpen for ``opened(face, geo, frac)``: sqrt(AU27 x AU26), the lips apart by frac MSN
    and the chin dropped by frac MSN in ENS (AU26's D_max 0.5)."""
    f = geo.fapu(face)
    return float(np.sqrt(min(frac, 1.0) * min(frac * f["MSN"] / f["ENS"] / 0.5, 1.0)))


def calibrate(rt, face, n=20, t0=0.0, rng=None):
    size = size_of(face)
    res = None
    for i in range(n):
        p = face if rng is None else face + rng.normal(0, 0.2, face.shape)
        res = rt.update(Landmarks(p, 1.0, size, t0 + i / RATE), t0 + i / RATE)
    return res


def test_calibrates_on_20_face_frames_then_weights_follow(face, geo) -> None:
    rt = Retargeter(geo.options())
    size = size_of(face)
    res = rt.update(Landmarks(face, 1.0, size, 0.0), 0.0)
    assert not res.calibrated and res.note == "calibrating 1/20" and res.face
    assert set(PAPER_AU_KEYS) <= set(res.aus) and all(v == 0 for v in res.aus.values())
    res = calibrate(rt, face, 19, 1 / RATE)
    assert res.calibrated and res.note == ""
    for frac in (0.2, 0.5, 0.9):
        res = rt.update(Landmarks(opened(face, geo, frac), 1.0, size, 2.0), 2.0)
        assert res.aus["AU27"] == pytest.approx(frac, abs=0.04)
        assert res.weights["jawOpen"] == pytest.approx(res.aus["JAW"])     # the lips apart and the chin dropped
        assert res.aus["JAW"] == pytest.approx(jaw_of(face, geo, frac), abs=0.04)
    assert set(res.weights) <= set(channels.ARKIT_NAMES)
    assert res.quat == pytest.approx(channels.euler_to_quat(*res.head), abs=1e-12)


@pytest.mark.parametrize("with_iris", [False, True])
def test_the_arkit_array_is_the_weights_dict(face, geo, with_iris) -> None:
    """``result.arkit`` (what the webcam source publishes from) holds exactly the weights
    dict's values at their ARKit indices and NaN for every channel not driven, on every
    frame: calibrating, expressive, with gaze (eyeLook* from tracker irises) and fading out."""
    rt = Retargeter(geo.options())
    size = size_of(face)
    iris = np.array([face[42:48].mean(axis=0), face[36:42].mean(axis=0)]) if with_iris else None
    seen_look = False
    for i in range(60):
        shape = opened(face, geo, 0.5) if 30 <= i < 40 else face
        lm = Landmarks(shape, 1.0, size, i / RATE, iris=iris) if i < 50 else None
        res = rt.update(lm, i / RATE)
        assert res.arkit.shape == (channels.N_ARKIT,)
        driven = {channels.ARKIT_NAMES[j] for j in np.flatnonzero(np.isfinite(res.arkit))}
        assert driven == set(res.weights)
        for name, v in res.weights.items():
            assert res.arkit[channels.ARKIT_NAMES.index(name)] == v
        seen_look = seen_look or "eyeLookInLeft" in driven
        if 30 <= i < 40:
            assert res.arkit[channels.ARKIT_NAMES.index("jawOpen")] > 0.1
    assert seen_look == with_iris


def test_smoothing_lags_a_step_and_settles(face, geo) -> None:
    rt = Retargeter(geo.options(filters=FilterOptions()))
    calibrate(rt, face, rng=np.random.default_rng(0))
    size = size_of(face)
    jaw = []
    for i in range(40):
        t = 1.0 + i / RATE
        jaw.append(rt.update(Landmarks(opened(face, geo, 0.6), 1.0, size, t), t).weights["jawOpen"])
    assert 0.05 < jaw[0] < 0.55                           # a filtered step: not all at once
    assert np.all(np.diff(jaw) > -0.01)
    assert jaw[-1] == pytest.approx(jaw_of(face, geo, 0.6), abs=0.04)


def test_lost_face_fades_out_and_comes_back(face, geo) -> None:
    rt = Retargeter(geo.options(filters=FilterOptions(enabled=False, fade_in_ms=100.0, fade_out_ms=300.0)))
    calibrate(rt, face)
    size = size_of(face)
    t = 1.0
    for _ in range(6):
        res = rt.update(Landmarks(opened(face, geo, 0.5), 1.0, size, t), t)
        t += 1 / RATE
    jaw = jaw_of(face, geo, 0.5)
    assert res.confidence == 1.0 and res.weights["jawOpen"] == pytest.approx(jaw, abs=0.04)
    seen = []
    for _ in range(12):
        res = rt.update(None, t)
        seen.append((res.confidence, res.weights["jawOpen"], res.face, res.note))
        t += 1 / RATE
    conf = [s[0] for s in seen]
    assert all(not s[2] and s[3] == "no face" for s in seen)
    # a linear fade-out over fade_out_ms = 300: one frame period less each frame, then 0
    expect = np.maximum(0.0, 1 - (np.arange(1, 13) / RATE) / 0.3)
    assert np.allclose(conf, expect, atol=1e-6), (conf, expect.tolist())
    assert conf[0] < 1.0 and conf[-1] == 0.0
    assert seen[3][1] == pytest.approx(jaw * seen[3][0], abs=0.03)   # weights fade with it
    assert rt.counters["no_face"] == 12
    res = rt.update(Landmarks(face, 1.0, size, t), t)
    assert res.face and res.calibrated and 0 < res.confidence < 1   # fading back in


@pytest.mark.parametrize("bad,counter,note", [
    (lambda p: p * np.nan, "nonfinite", "non-finite"),
    (lambda p: np.where(np.arange(68)[:, None] == 30, np.inf, p), "nonfinite", "non-finite"),
    (lambda p: p[:60], "bad_shape", "(68, 2)"),
    (lambda p: p.tolist(), "bad_shape", "(68, 2)"),
    (lambda p: np.ones((68, 2)), "degenerate", "degenerate"),
])
def test_bad_landmarks_are_counted_and_never_raise(face, geo, bad, counter, note) -> None:
    rt = Retargeter(geo.options())
    calibrate(rt, face)
    res = rt.update(Landmarks(bad(face), 1.0, size_of(face), 1.0), 1.0)
    assert not res.face and note in res.note and rt.counters[counter] == 1
    res = rt.update(Landmarks(face, 1.0, size_of(face), 1.1), 1.1)
    assert res.face


def test_low_confidence_and_bad_frame_size_count_as_no_face(face, geo) -> None:
    rt = Retargeter(geo.options())
    res = rt.update(Landmarks(face, 0.1, size_of(face), 0.0), 0.0)
    assert not res.face and "confidence 0.1 below 0.3" in res.note
    res = rt.update(Landmarks(face, float("nan"), size_of(face), 0.0), 0.1)
    assert not res.face and rt.counters["low_confidence"] == 2
    res = rt.update(Landmarks(face, 1.0, (0, 480), 0.2), 0.2)
    assert not res.face and "frame_size" in res.note and rt.counters["bad_frame_size"] == 1


def test_calibrate_recaptures_the_neutral(face, geo) -> None:
    rt = Retargeter(geo.options())
    calibrate(rt, face)
    smile = opened(face, geo, 0.3)
    size = size_of(face)
    assert rt.update(Landmarks(smile, 1.0, size, 1.0), 1.0).aus["AU27"] > 0.25
    rt.calibrate()
    for i in range(20):
        res = rt.update(Landmarks(smile, 1.0, size, 2 + i / RATE), 2 + i / RATE)
        if i < 19:
            assert res.aus["AU27"] > 0.25                 # the old neutral is used meanwhile
    assert res.aus["AU27"] == pytest.approx(0.0, abs=1e-6)
    assert rt.update(Landmarks(face, 1.0, size, 3.0), 3.0).aus["AU27"] == pytest.approx(0.0, abs=1e-6)


def test_neutral_is_saved_per_user_and_loaded_at_start(face, geo, tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path))
    opts = geo.options(neutral=NeutralOptions(mode="first", user="tester"))
    rt = Retargeter(opts)
    assert not rt.calibrated
    calibrate(rt, face)
    saved = tmp_path / "faced" / "neutral-tester.json"
    assert saved.is_file()
    again = Retargeter(opts)
    assert again.calibrated
    res = again.update(Landmarks(opened(face, geo, 0.5), 1.0, size_of(face), 0.0), 0.0)
    assert res.calibrated and res.aus["AU27"] == pytest.approx(0.5, abs=0.04)
    other = tmp_path / "x.json"
    assert rt.save_neutral(str(other)) == str(other)
    fresh = Retargeter(geo.options())
    assert fresh.load_neutral(str(other)) and fresh.calibrated
    assert not fresh.load_neutral(str(tmp_path / "missing.json"))
    # a corrupt file at start: counted, the pipeline still runs and calibrates anew
    saved.write_text("garbage")
    broken = Retargeter(opts)
    assert not broken.calibrated and broken.counters["neutral_load_errors"] == 1
    assert "not a faced neutral face" in broken.load_error
    note = broken.update(Landmarks(face, 1.0, size_of(face), 0.0), 0.0).note
    assert note.startswith("calibrating 1/20 (saved neutral not used:") and "not a faced" in note


def test_mirrored_frames_keep_the_subjects_sides(face, geo) -> None:
    size = size_of(face)
    smile_left = face.copy()
    msn = geo.fapu(face)["MSN"]
    smile_left[54] += 0.15 * msn * (-geo.down(face) + 0.5 * geo.left(face))
    mirror = lambda p: np.stack([size[0] - 1 - p[:, 0], p[:, 1]], axis=1)   # a selfie view
    # a tracker labels a mirrored image as if it were a face: relabel by the permutation
    from faced.retarget.action_units import MIRROR
    as_tracked = lambda p: mirror(p)[MIRROR]
    rt = Retargeter(geo.options(mirrored=True))
    calibrate(rt, as_tracked(face))
    res = rt.update(Landmarks(as_tracked(smile_left), 1.0, size, 1.0), 1.0)
    assert res.aus["AU12L"] > 0.1 and res.aus["AU12R"] == pytest.approx(0.0, abs=1e-6)
    assert np.allclose(mirror_landmarks(as_tracked(face), size[0]), face)


def test_head_offsets_scale_and_limits(face, geo) -> None:
    base = Retargeter(geo.options())
    calibrate(base, face)
    raw = base.update(Landmarks(face, 1.0, size_of(face), 1.0), 1.0).head
    rt = Retargeter(geo.options(pose=PoseOptions(offset=(5.0, -3.0, 0.0), scale=(-1.0, 1.0, 1.0),
                                                 limits=(60.0, 40.0, 1.0))))
    calibrate(rt, face)
    head = rt.update(Landmarks(face, 1.0, size_of(face), 1.0), 1.0).head
    assert head[0] == pytest.approx(-raw[0] + 5.0, abs=1e-6)
    assert head[1] == pytest.approx(max(min(raw[1] - 3.0, 40), -40), abs=1e-6)
    assert abs(head[2]) <= 1.0


def test_tracker_pose_used_when_preferred(face, geo) -> None:
    rt = Retargeter(geo.options(pose=PoseOptions(prefer_tracker=True)))
    res = rt.update(Landmarks(face, 1.0, size_of(face), 0.0, pose=(12.0, -4.0, 3.0)), 0.0)
    assert res.head == pytest.approx((12.0, -4.0, 3.0))


def test_pose_can_be_switched_off_entirely(face, geo) -> None:
    rt = Retargeter(geo.options(pose=PoseOptions(enabled=False), compensate_rotation=False))
    res = calibrate(rt, face)
    assert res.head == (0.0, 0.0, 0.0) and res.calibrated
    res = rt.update(Landmarks(opened(face, geo, 0.4), 1.0, size_of(face), 1.0), 1.0)
    assert res.aus["AU27"] == pytest.approx(0.4, abs=0.04)
    assert all(math.isfinite(v) for v in res.weights.values())


def test_inline_mapping_table_and_auto_neutral(face, geo) -> None:
    from faced import schema
    from faced.retarget.options import RetargetOptions
    opts = schema.build(RetargetOptions, {
        "mapping_table": {"jawOpen": {"AU27": 0.5}, "eyeBlink_L": {"AU43L": 1.0}},
        "neutral": {"mode": "auto", "frames": 10, "load_at_start": False, "save_on_capture": False},
        "filters": {"enabled": False, "fade_in_ms": 0.0},
        "compensate_rotation": False,
        "robust": {"noise_floor": 0.0, "plausibility": False},
    })
    rt = Retargeter(opts)
    assert rt.mapping.name == "inline" and set(rt.outputs) >= {"jawOpen", "eyeBlinkLeft"}
    res = calibrate(rt, face, 10)
    assert res.calibrated
    res = rt.update(Landmarks(opened(face, geo, 0.6), 1.0, size_of(face), 1.0), 1.0)
    assert res.weights["jawOpen"] == pytest.approx(0.3, abs=0.03)
    assert set(res.weights) == {"jawOpen", "eyeBlinkLeft"}


def test_bad_options_fail_at_construction(geo) -> None:
    from faced.errors import ConfigError, SourceError
    with pytest.raises(SourceError, match="unknown AU keys"):
        Retargeter(geo.options(d_max={"AU99": 1.0}))
    with pytest.raises(SourceError, match="must be > 0"):
        Retargeter(geo.options(d_max={"AU27": 0.0}))
    with pytest.raises(ConfigError, match="mapping"):
        Retargeter(geo.options(mapping="no-such-character"))
    with pytest.raises(ConfigError, match="an AU key"):
        Retargeter(geo.options(mapping_table={"jawOpen": {"AU0": 1.0}}))


def test_eyes_closed_during_calibration_is_rejected_then_recaptured(face, geo) -> None:
    closed = face.copy()
    closed[[37, 38, 43, 44]] = face[[41, 40, 47, 46]]
    rt = Retargeter(geo.options())
    size = size_of(face)
    notes = [rt.update(Landmarks(closed, 1.0, size, i / RATE), i / RATE).note for i in range(20)]
    assert "degenerate neutral face" in notes[-1] and not rt.calibrated
    assert rt.counters["neutral_rejected"] == 1
    res = calibrate(rt, face, 20, 1.0)
    assert res.calibrated
    assert rt.update(Landmarks(closed, 1.0, size, 3.0), 3.0).aus["AU43L"] == 1.0


def test_pose_output_off_but_compensation_on(face, geo) -> None:
    rt = Retargeter(geo.options(pose=PoseOptions(enabled=False), compensate_rotation=True))
    res = calibrate(rt, face)
    assert res.head == (0.0, 0.0, 0.0) and res.calibrated
    res = rt.update(Landmarks(face, 1.0, size_of(face), 1.0, pose=(5.0, 1.0, 2.0)), 1.0)
    assert res.head == pytest.approx((5.0, 1.0, 2.0))           # the tracker's, when it has one


def test_per_frame_complex_products_stay_single_threaded() -> None:
    """OpenBLAS runs a complex matrix-vector product of 4096 entries or more on its worker
    threads; on a loaded machine waking them cost milliseconds per frame (a 69 x 68 product
    measured 7 ms median).  The measures' per-frame products stay below that size."""
    from faced.retarget import measures
    for m in (measures._DIFF, measures._CENTRE):
        assert m.dtype == complex and m.shape[1] == 68 and m.size < 4096, m.shape
