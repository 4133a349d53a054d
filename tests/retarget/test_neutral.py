"""Neutral face capture: first-N mean, re-capture, running median, per-user files."""

from __future__ import annotations

import json

import numpy as np
import pytest

from faced.errors import SourceError
from faced.retarget import action_units as au
from faced.retarget.neutral import NeutralTracker, default_path
from faced.retarget.options import NeutralOptions


def feed(tr: NeutralTracker, shapes, t0=0.0):
    changed = []
    for i, s in enumerate(shapes):
        changed.append(tr.add(s, np.zeros(3), None, t0 + i / 30))
    return changed


def test_first_mode_is_the_mean_of_the_first_20_frames(face, geo) -> None:
    rng = np.random.default_rng(0)
    shapes = [geo.similarity(face + rng.normal(0, 0.5, face.shape), rng.uniform(0.8, 1.2), rng.uniform(-10, 10),
                             rng.uniform(-20, 20, 2)) for _ in range(25)]
    tr = NeutralTracker(NeutralOptions(mode="first", ), frontal=False)
    changed = feed(tr, shapes)
    assert changed.index(True) == 19 and sum(changed) == 1 and not tr.capturing
    # same shape as the aligned mean of the first 20 (up to the canonical similarity)
    want = au.canonical(np.mean([au.align_to(au.canonical(s), au.canonical(shapes[0])) for s in shapes[:20]], axis=0))
    assert np.allclose(tr.face.shape, want, atol=1e-9)
    # close to the face itself: the noise (0.5 px per coordinate, 100 / eye distance
    # canonical units a pixel) averaged over 20 frames leaves an RMS of sigma / sqrt(20)
    # per coordinate; measured 0.84-1.32 of that over 900 draws (mean 1.03, sd 0.07) and
    # >= 3.7 for one frame, so the bound 1.6 (the noise of fewer than 8 frames) fails any
    # capture that averaged too few of them
    sigma = 0.5 * 100.0 / np.linalg.norm(face[42:48].mean(axis=0) - face[36:42].mean(axis=0))
    err = au.align_to(tr.face.shape, au.canonical(face)) - au.canonical(face)
    assert np.sqrt(np.mean(err ** 2)) < 1.6 * sigma / np.sqrt(20), np.sqrt(np.mean(err ** 2)) / sigma * np.sqrt(20)


def test_recapture_replaces_the_neutral_after_n_new_frames(face, geo) -> None:
    tr = NeutralTracker(NeutralOptions(mode="first", frames=5), frontal=False)
    feed(tr, [face] * 5)
    first = tr.face
    other = face.copy()
    other[[65, 66, 67]] += 0.3 * geo.fapu(face)["MSN"] * geo.down(face)
    tr.recapture()
    assert tr.capturing and tr.face is first               # the old one stays in use meanwhile
    assert feed(tr, [other] * 5) == [False] * 4 + [True]
    assert tr.face is not first
    comp = au.AUComputer(tr.face)
    assert comp.as_dict(comp(other))["AU27"] == pytest.approx(0.0, abs=1e-9)


def test_degenerate_capture_is_rejected_and_retried(face) -> None:
    closed = face.copy()
    closed[[37, 38, 43, 44]] = face[[41, 40, 47, 46]]
    tr = NeutralTracker(NeutralOptions(mode="first", frames=3), frontal=False)
    assert feed(tr, [closed] * 3) == [False] * 3
    assert tr.face is None and tr.rejected == 1 and "degenerate neutral" in tr.last_error and tr.capturing
    assert feed(tr, [face] * 3)[-1] is True


def test_auto_mode_follows_a_running_median(face, geo) -> None:
    """Auto mode: a neutral after `frames` face frames, then the median over the window, so
    brief expressions do not move it but a lasting change of rest face does."""
    opts = NeutralOptions(mode="auto", frames=10, auto_window_s=4.0, auto_every=2)
    tr = NeutralTracker(opts, frontal=False)
    assert feed(tr, [face] * 10)[-1] is True and tr.face is not None
    feed(tr, [face] * 50, t0=10 / 30)
    smile = face.copy()
    smile[[48, 54]] += 0.2 * geo.fapu(face)["MSN"] * (-geo.down(face))
    feed(tr, [smile] * 30, t0=60 / 30)                     # 1 s of a smile: a minority
    comp = au.AUComputer(tr.face)
    assert max(comp(face)) < 0.05
    feed(tr, [smile] * 240, t0=90 / 30)                    # 8 s: the rest face has changed
    comp = au.AUComputer(tr.face)
    assert max(comp(smile)) < 0.05


def test_save_and_load_per_user(face, tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path))
    assert default_path("ana") == tmp_path / "faced" / "neutral-ana.json"
    assert default_path("../x y") == tmp_path / "faced" / "neutral-.._x_y.json"
    tr = NeutralTracker(NeutralOptions(mode="first", user="ana", frames=2), frontal=True)
    with pytest.raises(SourceError, match="no neutral face to save"):
        tr.save()
    feed(tr, [face] * 2)
    p = tr.save()
    assert p == tmp_path / "faced" / "neutral-ana.json"
    data = json.loads(p.read_text())
    assert data["version"] == 1 and data["frontal"] is True and len(data["shape"]) == 68
    other = NeutralTracker(NeutralOptions(mode="first", user="ana"), frontal=True)
    assert other.load() is True and not other.capturing
    assert np.allclose(other.face.shape, tr.face.shape, atol=1e-3)
    assert NeutralTracker(NeutralOptions(mode="first", user="bob"), frontal=True).load() is False


def test_bad_neutral_files_are_clear_errors(face, tmp_path) -> None:
    p = tmp_path / "n.json"
    tr = NeutralTracker(NeutralOptions(mode="first", path=str(p), frames=1), frontal=False)
    feed(tr, [face])
    tr.save()
    with pytest.raises(SourceError, match="compensate_rotation=False.*calibrate again"):
        NeutralTracker(NeutralOptions(mode="first", path=str(p)), frontal=True).load()
    p.write_text("{not json")
    with pytest.raises(SourceError, match="not a faced neutral face"):
        NeutralTracker(NeutralOptions(mode="first", path=str(p)), frontal=False).load()
    p.write_text(json.dumps({"version": 7, "shape": face.tolist()}))
    with pytest.raises(SourceError, match="version 7"):
        NeutralTracker(NeutralOptions(mode="first", path=str(p)), frontal=False).load()
    p.write_text(json.dumps({"version": 1, "shape": np.zeros((68, 2)).tolist()}))
    with pytest.raises(SourceError, match="degenerate|coincide"):
        NeutralTracker(NeutralOptions(mode="first", path=str(p)), frontal=False).load()
