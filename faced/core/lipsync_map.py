"""Lip-sync mappings: Llorach's three shapes (kiss, lipsClosed, jaw) -> ARKit channels
and -> VRM A I U E O.

Pure module (numpy only).  :class:`LipsyncMapping` consumes the three shapes and emits
channel values; :func:`vrm_visemes` emits VRM 0.x weights.
"""

from __future__ import annotations

import numpy as np

from faced import channels
from faced.core.linear import LinearMap
from faced.errors import ConfigError

__all__ = ["DEFAULT_MAPPING", "SHAPES", "VRM_VISEMES", "LipsyncMapping", "vrm_visemes"]

#: The three shapes, in the paper's order.
SHAPES: tuple[str, ...] = ("kiss", "lipsClosed", "jaw")

#: Default mapping of the three shapes to ARKit channels (coefficients).  The paper's
#: jaw rarely exceeds 0.3 on speech (a loud sustained "aa" gives about 0.25), so it is
#: amplified to open the jaw about halfway; kiss is high through most voiced speech
#: with the paper's threshold, so it is damped.
DEFAULT_MAPPING: dict[str, dict[str, float]] = {
    "jaw": {"jawOpen": 2.0, "mouthLowerDownLeft": 0.5, "mouthLowerDownRight": 0.5},
    "kiss": {"mouthPucker": 0.5, "mouthFunnel": 0.3},
    "lipsClosed": {"mouthClose": 0.5, "mouthPressLeft": 0.3, "mouthPressRight": 0.3},
}


class LipsyncMapping:
    """Linear map of (kiss, lipsClosed, jaw) onto ARKit channels, clamped to [0, 1].

    ``table`` is ``{shape: {ARKit name: coefficient}}`` with shapes ``kiss``,
    ``lipsClosed``, ``jaw``.  With ``close_within_jaw`` (default) ``mouthClose`` never
    exceeds ``jawOpen`` (ARKit's mouthClose is a corrective over an open jaw: past it
    the lips would pass through each other).  Consumes three floats, emits channel
    values for :attr:`names` (the channels the table touches).
    """

    def __init__(self, table: dict[str, dict[str, float]] | None = None,
                 close_within_jaw: bool = True, path: str = "mapping") -> None:
        table = DEFAULT_MAPPING if table is None else table
        names: list[str] = []
        rows: dict[str, dict[str, float]] = {}
        for shape, mix in table.items():
            if shape not in SHAPES:
                raise ConfigError(f"{path}.{shape}", mix, "one of " + ", ".join(SHAPES))
            if not isinstance(mix, dict):
                raise ConfigError(f"{path}.{shape}", mix, "a table {ARKit name = coefficient}")
            for ch, coef in mix.items():
                canon = channels.canonical(ch)
                if canon is None or channels.INDEX[canon] >= channels.N_ARKIT:
                    raise ConfigError(f"{path}.{shape}.{ch}", coef, "an ARKit blendshape name")
                if isinstance(coef, bool) or not isinstance(coef, (int, float)) or not -4 <= coef <= 4:
                    raise ConfigError(f"{path}.{shape}.{ch}", coef, "a number in -4 .. 4")
                if canon not in names:
                    names.append(canon)
                row = rows.setdefault(canon, {})
                row[shape] = row.get(shape, 0.0) + float(coef)
        self.linear = LinearMap.from_table(rows, SHAPES, names)   # (kiss, lipsClosed, jaw) -> names
        self.names: tuple[str, ...] = self.linear.outputs
        self.matrix = self.linear.matrix
        self.index = np.array([channels.INDEX[n] for n in names], dtype=np.intp)
        self._close = names.index("mouthClose") if close_within_jaw and "mouthClose" in names else None
        self._jaw = names.index("jawOpen") if "jawOpen" in names else None
        self.mask = np.zeros(channels.N_CHANNELS, dtype=bool)
        self.mask[self.index] = True

    def values(self, kiss: float, lips_closed: float, jaw: float) -> np.ndarray:
        """Channel values (aligned with :attr:`names`)."""
        v = self.linear.apply(np.array([kiss, lips_closed, jaw]))
        if self._close is not None:
            v[self._close] = min(v[self._close], v[self._jaw]) if self._jaw is not None else 0.0
        out: np.ndarray = v
        return out

    def weights(self, kiss: float, lips_closed: float, jaw: float) -> dict[str, float]:
        """``{ARKit name: value}``."""
        return dict(zip(self.names, map(float, self.values(kiss, lips_closed, jaw))))

    def vector(self, kiss: float, lips_closed: float, jaw: float) -> tuple[np.ndarray, np.ndarray]:
        """Full channel vector and mask for a :class:`~faced.core.frame.Sample`."""
        out = np.zeros(channels.N_CHANNELS)
        out[self.index] = self.values(kiss, lips_closed, jaw)
        return out, self.mask.copy()


VRM_VISEMES: tuple[str, ...] = ("A", "I", "U", "E", "O")


def vrm_visemes(kiss: float, lips_closed: float, jaw: float) -> dict[str, float]:
    """VRM 0.x A I U E O weights straight from the three shapes (for VRM characters
    driven without the ARKit detour).  A heuristic, documented in docs/lipsync.md:
    an open jaw without rounding is A, with rounding O; rounding without jaw is U;
    high-frequency energy (lipsClosed: fricatives, front vowels) with little jaw is I,
    with some jaw E.  The five weights sum to at most 1."""
    k, c, j = (min(1.0, max(0.0, float(v))) for v in (kiss, lips_closed, jaw))
    out = {
        "A": j * (1.0 - k) * (1.0 - c),
        "O": j * k,
        "U": (1.0 - j) * k,
        "E": j * (1.0 - k) * c,
        "I": (1.0 - j) * (1.0 - k) * c,
    }
    total = sum(out.values())
    if total > 1.0:
        out = {n: v / total for n, v in out.items()}
    return {n: out[n] for n in VRM_VISEMES}


