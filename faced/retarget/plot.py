"""Plot offline records: AU curves, the busiest weight curves and the head angles over
time, into a PNG (matplotlib with the Agg backend: no display needed).

Consumes the dicts of the offline format (see :func:`faced.retarget.offline.record`);
emits an image file.  matplotlib is imported only when plotting.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from faced.errors import ConfigError

__all__ = ["compare", "figure", "plot_records", "styles"]


def compare(records: list[dict], reference: dict[int, dict[str, float]], top: int = 12
            ) -> list[tuple[str, int, float, float]]:
    """Our weights against a reference, per channel it has: ``(name, frames, r, MAE)``
    over the frames where ours sees a face and the reference has the channel (r is NaN when
    either side is constant there).  The ``top`` channels that move most on either side, so
    a reference's expression we miss is listed as well as one we make up."""
    from faced.channels import ARKIT_NAMES
    index = [r.get("i", n) for n, r in enumerate(records)]
    ours = {k for r in records for k in r.get("weights", {})}
    names = sorted((ours | set(ARKIT_NAMES)) & {k for v in reference.values() for k in v})
    rows = []
    for k in names:       # an ARKit channel we do not drive is 0, as in the daemon's frames
        pairs = [(r.get("weights", {}).get(k, 0.0), reference[i][k]) for i, r in zip(index, records)
                 if r.get("face", True) and k in reference.get(i, {})]
        if len(pairs) < 2:
            continue
        a = np.array(pairs, dtype=float)
        sd = a.std(axis=0)
        r = float(np.corrcoef(a.T)[0, 1]) if (sd > 1e-9).all() else float("nan")
        rows.append((float(sd.max()), k, len(a), r, float(np.abs(a[:, 0] - a[:, 1]).mean())))
    rows.sort(key=lambda row: (-row[0], row[1]))
    return [(k, n, r, mae) for _sd, k, n, r, mae in rows[:top]]


def styles(n: int) -> list[tuple[tuple[float, float, float, float], str]]:
    """``n`` distinct (colour, line style) pairs: tab20's 20 colours, solid, then dashed,
    dotted and dash-dotted (matplotlib's default cycle repeats its 10 colours, so the 11th
    AU curve had the first one's colour and the legend could not tell them apart)."""
    from matplotlib import colormaps

    colours = [colormaps["tab20"](i) for i in (*range(0, 20, 2), *range(1, 20, 2))]   # dark hues first
    dashes = ["-", "--", ":", "-."]
    return [(colours[i % 20], dashes[(i // 20) % 4]) for i in range(n)]


def _draw(ax, t: np.ndarray, curves: list[tuple[str, np.ndarray]]) -> None:
    for (k, v), (colour, dash) in zip(curves, styles(len(curves))):
        ax.plot(t, v, dash, color=colour, label=k, lw=1)


def plot_records(records: list[dict], path: str | os.PathLike, title: str = "", max_weights: int = 12,
                 reference: dict[int, dict[str, float]] | None = None) -> None:
    """Write the figure to ``path`` (PNG).  ConfigError if matplotlib is missing.
    ``reference``: per frame index ``{channel: value}`` (e.g. MediaPipe's learned
    blendshapes): the channels :func:`compare` picks get a panel each, ours solid and the
    reference dashed, with r and MAE in the panel's title."""
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as err:
        raise ConfigError("--plot", str(path), "matplotlib installed (pip install matplotlib)") from err
    fig = figure(records, title, max_weights, reference)
    try:
        fig.savefig(os.fspath(path), dpi=100)
    except OSError as err:
        raise ConfigError("--plot", str(path), f"a writable image path ({err.strerror})") from err
    finally:
        plt.close(fig)


def figure(records: list[dict], title: str = "", max_weights: int = 12,
           reference: dict[int, dict[str, float]] | None = None) -> Any:   # a matplotlib Figure
    """The figure :func:`plot_records` writes (matplotlib needed; the caller closes it)."""
    import matplotlib.pyplot as plt
    t = np.array([r["t"] for r in records], dtype=float)
    face = np.array([r.get("face", False) for r in records], dtype=bool)
    au_keys = list(records[0].get("aus", {})) if records else []
    w_keys = sorted({k for r in records for k in r.get("weights", {})})
    w = (np.array([[r.get("weights", {}).get(k, 0.0) for k in w_keys] for r in records]) if w_keys
         else np.zeros((len(records), 0)))
    busiest = [w_keys[j] for j in np.argsort(-w.std(axis=0))[:max_weights]] if w_keys else []
    rows = compare(records, reference, max_weights) if reference else []
    if rows and reference:
        fig = plt.figure(figsize=(12, 15))
        grid = fig.add_gridspec(6, 4, height_ratios=[3, 3, 1.6, 1.6, 1.6, 3])
        axes = [fig.add_subplot(grid[0, :])]
        axes += [fig.add_subplot(grid[1, :], sharex=axes[0]), fig.add_subplot(grid[5, :], sharex=axes[0])]
        _compare_panels(fig, grid, axes[0], t, records, reference, rows)
    else:
        fig, axes = plt.subplots(3, 1, figsize=(12, 9), sharex=True)
    ax = axes[0]
    au_curves = [(k, np.array([r["aus"].get(k, 0.0) for r in records])) for k in au_keys]
    _draw(ax, t, [(k, v) for k, v in au_curves if v.max() > 0.02])
    ax.set_ylabel("AU weight")
    ax.set_ylim(-0.02, 1.02)
    ax.legend(ncol=6, fontsize=7, loc="upper right")
    ax = axes[1]
    _draw(ax, t, [(k, w[:, w_keys.index(k)]) for k in busiest])
    ax.set_ylabel("ARKit weight")
    ax.set_ylim(-0.02, 1.02)
    if busiest:
        ax.legend(ncol=4, fontsize=7, loc="upper right")
    ax = axes[2]
    for k in ("yaw", "pitch", "roll"):
        ax.plot(t, [r.get("head", {}).get(k, 0.0) for r in records], label=k, lw=1)
    ax.set_ylabel("head (deg)")
    ax.set_xlabel("time (s)")
    ax.legend(fontsize=7, loc="upper right")
    for a in fig.axes:                               # shade frames without a face
        for i in np.flatnonzero(~face):
            a.axvspan(t[i] - 0.5 / 30, t[i] + 0.5 / 30, color="0.9", lw=0)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def _compare_panels(fig, grid, first, t: np.ndarray, records: list[dict],
                    reference: dict[int, dict[str, float]], rows: list[tuple[str, int, float, float]]) -> None:
    """One small panel per compared channel: ours solid, the reference dashed, r and MAE in
    its title (from :func:`compare`)."""
    index = [r.get("i", n) for n, r in enumerate(records)]
    for j, (k, _n, r, mae) in enumerate(rows):
        ax = fig.add_subplot(grid[2 + j // 4, j % 4], sharex=first)
        ours = np.array([rec.get("weights", {}).get(k, 0.0) for rec in records], dtype=float)
        ref = np.array([reference.get(i, {}).get(k, np.nan) for i in index], dtype=float)
        ax.plot(t, ours, lw=1, label="ours")
        ax.plot(t, ref, "--", color="k", lw=0.8, label="reference")
        ax.set_ylim(-0.02, 1.02)
        ax.set_title(f"{k}  r {'-' if not np.isfinite(r) else f'{r:.2f}'}  MAE {mae:.3f}", fontsize=8)
        ax.tick_params(labelsize=7)
        if j == 0:
            ax.legend(fontsize=7, loc="upper right")
