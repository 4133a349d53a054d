"""The offline record's number rounding: the same floats (and JSON bytes) as round()."""

from __future__ import annotations

import json

import numpy as np

from faced.retarget.offline import rounded


def test_rounded_gives_the_floats_round_gives() -> None:
    rng = np.random.default_rng(7)
    vals = [float(v) for v in rng.uniform(-1.5, 1.5, 20000)]
    # exact and near halves at 5 digits, signed zeros, tiny and large values
    vals += [(k + 0.5) / 1e5 for k in range(-2000, 2000)] + [k / 1e5 + 5e-6 for k in range(-2000, 2000)]
    vals += [0.0, -0.0, -1e-7, 1e-300, 12345.678915, 0.123455, 1.000005, 2.675]
    d = {f"k{i}": v for i, v in enumerate(vals)}
    for digits in (0, 3, 5, 6):
        exp = {k: round(v, digits) for k, v in d.items()}
        got = rounded(d, digits=digits)[0]
        assert json.dumps(got) == json.dumps(exp), digits


def test_rounded_falls_back_for_odd_values() -> None:
    for odd in (float("nan"), float("inf"), -float("inf"), 1e300, 3):
        d = {"a": 0.123456789, "b": odd}
        assert json.dumps(rounded({"c": 0.5}, d)) == json.dumps([{"c": 0.5}, {k: round(v, 5) for k, v in d.items()}])
    assert rounded({}, {}) == [{}, {}]
