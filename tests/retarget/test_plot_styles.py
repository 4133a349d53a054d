"""``faced process --plot``: every curve of a panel has its own colour and line style (the
default cycle repeated its 10 colours: the 11th AU was drawn as the first)."""

import numpy as np

from faced.channels import ARKIT_NAMES
from faced.retarget.plot import figure, styles


def _records(n_aus: int, n_weights: int, frames: int = 60) -> list[dict]:
    t = np.arange(frames) / 30.0
    return [{"t": float(ti), "face": True,
             "aus": {f"AU{k:02d}": float(0.5 + 0.4 * np.sin(ti * (k + 1))) for k in range(n_aus)},
             "weights": {name: float(0.5 + 0.4 * np.cos(ti * (j + 1)))
                         for j, name in enumerate(ARKIT_NAMES[:n_weights])},
             "head": {"yaw": 0.0, "pitch": 0.0, "roll": 0.0}} for ti in t]


def test_every_curve_of_a_panel_is_told_apart():
    import matplotlib.pyplot as plt

    fig = figure(_records(17, 12))
    try:
        aus, weights = fig.axes[0], fig.axes[1]
        for ax, n in ((aus, 17), (weights, 12)):
            drawn = [(tuple(np.round(line.get_color(), 4)), line.get_linestyle()) for line in ax.get_lines()]
            assert len(drawn) == n and len(set(drawn)) == n, drawn
        legend = [txt.get_text() for txt in aus.get_legend().get_texts()]
        assert legend == [f"AU{k:02d}" for k in range(17)]
    finally:
        plt.close(fig)
    many = styles(45)
    assert len(set((tuple(c), d) for c, d in many)) == 45
