"""bench.fidelity --smile-snr's candidates (bench/fidelity_smile.py) on real annotated faces:
the paper's candidate is the pipeline's own smile state on both sides, and the candidates
put through the gate respond to a smile (corners up and out) on its own side (docs/fidelity.md,
round 18)."""

from __future__ import annotations

import numpy as np
import pytest

from bench.fidelity_smile import CANDIDATES, PAPER, candidate
from faced.retarget.action_units import canonical
from faced.retarget.measures import MEASURE_INDEX, measure_shape


def _aligned(points: np.ndarray) -> np.ndarray:
    c = canonical(points)
    return (c[:, 0] + 1j * c[:, 1])[None, :]


def test_the_papers_candidate_is_the_pipelines_smile_state(face) -> None:
    m = measure_shape(canonical(face))
    w = _aligned(face)
    assert candidate(PAPER, w, "L")[0] == pytest.approx(m[MEASURE_INDEX["smileL"]], abs=1e-9)
    assert candidate(PAPER, w, "R")[0] == pytest.approx(m[MEASURE_INDEX["smileR"]], abs=1e-9)
    # the two sides differ on a real face: a side read from the wrong points would be seen
    assert abs(m[MEASURE_INDEX["smileL"]] - m[MEASURE_INDEX["smileR"]]) > 1e-3


@pytest.mark.parametrize("side, corners, out", [("L", (54, 64), 1.0), ("R", (48, 60), -1.0)])
def test_the_gated_candidates_rise_with_a_smile_on_its_own_side_only(face, geo, side, corners, out) -> None:
    """The paper's and round 18's A, B and UP (the ones put through the benchmark's gate).  Not
    every candidate does on every face: a nose reference that reaches up to 30 falls on
    breakingbad's right corner with this smile (up, half as much out)."""
    c = canonical(face)                              # eye centres 100 apart, x to the subject's left, y down
    msn = geo.fapu(c)["MSN"]
    smiled = c.copy()
    smiled[list(corners)] += 0.2 * msn * np.array([0.5 * out, -1.0])      # up and out by 0.2 MSN
    other = "R" if side == "L" else "L"
    w0, w1 = (np.array([p[:, 0] + 1j * p[:, 1]]) for p in (c, smiled))
    for name in (PAPER, "c54+64 n31-35 e42-47", "c54+64 n31-35 e42+45", "c54+64 up+0.5 out"):
        assert candidate(name, w1, side)[0] > candidate(name, w0, side)[0] + 0.01 * msn, name   # a twentieth of it
    for name in CANDIDATES:                 # the other side reads none of it
        assert candidate(name, w1, other)[0] == pytest.approx(candidate(name, w0, other)[0], abs=1e-9), name


def test_the_pipelines_smile_states_are_what_the_weights_read(carphone_dlib) -> None:
    """bench.fidelity --smile-snr's pipeline_states (docs/fidelity.md, round 20) on carphone
    tracked by dlib, today's defaults: the smile states it rebuilds from the measures, the
    head pose's share and the jaw closing's are AU12L/R's raw values as the pipeline read
    them, on every frame with weights; both shares act on this clip (he turns his head and
    closes his jaw between words), so the equality is not that of an untouched measure."""
    from bench.fidelity_smile import pipeline_states
    from faced.retarget.options import NeutralOptions, RetargetOptions

    frames = [(i / 30, lm) for i, lm in enumerate(carphone_dlib)]
    st = pipeline_states(frames, RetargetOptions(neutral=NeutralOptions(load_at_start=False, save_on_capture=False)))
    ok = np.isfinite(st["raw"][:, 0])
    assert ok.sum() >= 80, ok.sum()
    np.testing.assert_allclose(st["state"][ok], st["raw"][ok], atol=1e-9)
    assert np.abs(st["pose"][ok]).max() > 0.05 and np.abs(st["jaw"][ok]).max() > 0.05
    assert np.isfinite(st["gap"][ok]).all() and (st["jaw_open"][ok] >= 0).all()
