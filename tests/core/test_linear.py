"""The one linear-map class: a table compiled once, clipped products, bias, tables back."""

import numpy as np
import pytest

from faced.core.linear import LinearMap


def test_table_compiles_to_a_clipped_matrix_with_bias():
    m = LinearMap.from_table({"smile": {"l": 0.5, "r": 0.5}, "wide": {"l": 2.0}}, ["l", "r"],
                             bias={"wide": -0.5, "base": 0.25})
    assert m.outputs == ("smile", "wide", "base")
    assert m.apply(np.array([0.4, 0.8])).tolist() == pytest.approx([0.6, 0.3, 0.25])
    assert m.apply(np.array([1.0, 1.0])).tolist() == pytest.approx([1.0, 1.0, 0.25])   # clipped at 1
    assert m.apply(np.array([0.0, 0.0])).tolist() == pytest.approx([0.0, 0.0, 0.25])   # -0.5 clipped at 0
    assert m.as_table() == {"smile": {"l": 0.5, "r": 0.5}, "wide": {"l": 2.0}, "base": {}}


def test_columns_spread_each_input_and_pairs_add_up():
    m = LinearMap.from_columns({"jaw": {"jawOpen": 2.0, "mouthClose": 0.25}, "kiss": {"mouthClose": 0.25}},
                               ["kiss", "jaw"])
    assert m.outputs == ("jawOpen", "mouthClose")
    assert m.matrix.tolist() == [[0.0, 2.0], [0.25, 0.25]]
    with pytest.raises(ValueError, match="expected"):
        LinearMap(["a"], ["x", "y"], np.zeros((2, 2)))
