"""A linear map with a clip: ``out = clip(M @ x + bias, lo, hi)``, compiled from a table.

Pure (numpy).  The one shape behind faced's tables of coefficients: character profiles
(ARKit weights -> a character's shapes), retarget mappings (action units -> ARKit) and
the lip-sync mapping (kiss, lipsClosed, jaw -> ARKit).  A table is
``{output: {input: coefficient}}`` (repeated pairs add up); the matrix is built once at
construction, :meth:`apply` is one matrix product and a clip.  Checking the names and
the coefficients' ranges stays with each caller, which knows the key paths to report.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence

import numpy as np

__all__ = ["LinearMap"]


class LinearMap:
    """``outputs`` x ``inputs`` coefficients plus a bias per output, clipped to [lo, hi]."""

    def __init__(self, outputs: Sequence[str], inputs: Sequence[str], matrix: np.ndarray,
                 bias: np.ndarray | None = None, lo: float = 0.0, hi: float = 1.0) -> None:
        self.outputs: tuple[str, ...] = tuple(outputs)
        self.inputs: tuple[str, ...] = tuple(inputs)
        self.matrix = np.asarray(matrix, dtype=float)
        if self.matrix.shape != (len(self.outputs), len(self.inputs)):
            raise ValueError(f"matrix of shape {self.matrix.shape}: expected "
                             f"({len(self.outputs)}, {len(self.inputs)}) for the outputs and inputs")
        self.bias = np.zeros(len(self.outputs)) if bias is None else np.asarray(bias, dtype=float)
        self.lo, self.hi = float(lo), float(hi)
        self._has_bias = bool(np.any(self.bias))

    @classmethod
    def from_table(cls, table: Mapping[str, Mapping[str, float]], inputs: Sequence[str],
                   outputs: Iterable[str] | None = None, bias: Mapping[str, float] | None = None,
                   lo: float = 0.0, hi: float = 1.0) -> LinearMap:
        """From ``{output: {input: coefficient}}``; ``outputs`` fixes the row order (default:
        the table's order, then any output only the bias names)."""
        bias = bias or {}
        names = list(outputs) if outputs is not None else list(dict.fromkeys([*table, *bias]))
        col = {n: j for j, n in enumerate(inputs)}
        row = {n: i for i, n in enumerate(names)}
        m = np.zeros((len(names), len(col)))
        for out, terms in table.items():
            for name, coef in terms.items():
                m[row[out], col[name]] += float(coef)
        b = np.array([float(bias.get(n, 0.0)) for n in names])
        return cls(names, inputs, m, b, lo, hi)

    @classmethod
    def from_columns(cls, table: Mapping[str, Mapping[str, float]], inputs: Sequence[str],
                     lo: float = 0.0, hi: float = 1.0) -> LinearMap:
        """From ``{input: {output: coefficient}}`` (each input's spread over outputs); the
        outputs in order of first appearance."""
        rows: dict[str, dict[str, float]] = {}
        for name, terms in table.items():
            for out, coef in terms.items():
                rows.setdefault(out, {})
                rows[out][name] = rows[out].get(name, 0.0) + float(coef)
        return cls.from_table(rows, inputs, lo=lo, hi=hi)

    def apply(self, x: np.ndarray) -> np.ndarray:
        """The clipped outputs for an input vector aligned with :attr:`inputs`."""
        out = self.matrix @ x
        if self._has_bias:
            out += self.bias
        np.maximum(out, self.lo, out=out)
        result: np.ndarray = np.minimum(out, self.hi, out=out)
        return result

    def as_table(self) -> dict[str, dict[str, float]]:
        """``{output: {input: coefficient}}`` for the non-zero coefficients."""
        return {out: {self.inputs[j]: float(self.matrix[i, j]) for j in np.flatnonzero(self.matrix[i])}
                for i, out in enumerate(self.outputs)}
