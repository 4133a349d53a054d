"""Plot offline records: AU curves, the busiest weight curves and the head angles over
time, into a PNG (matplotlib with the Agg backend: no display needed).

Consumes the dicts of the offline format (see :func:`faced.retarget.offline.record`);
emits an image file.  matplotlib is imported only when plotting.
"""

from __future__ import annotations

import os

import numpy as np

from faced.errors import ConfigError

__all__ = ["plot_records"]


def plot_records(records: list[dict], path: str | os.PathLike, title: str = "", max_weights: int = 12,
                 reference: dict[int, dict[str, float]] | None = None) -> None:
    """Write the figure to ``path`` (PNG).  ConfigError if matplotlib is missing.
    ``reference``: per frame index ``{channel: value}`` (e.g. MediaPipe's learned
    blendshapes), drawn dashed in the colour of the same channel of ours."""
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as err:
        raise ConfigError("--plot", str(path), "matplotlib installed (pip install matplotlib)") from err
    t = np.array([r["t"] for r in records], dtype=float)
    face = np.array([r.get("face", False) for r in records], dtype=bool)
    au_keys = list(records[0].get("aus", {})) if records else []
    w_keys = sorted({k for r in records for k in r.get("weights", {})})
    w = (np.array([[r.get("weights", {}).get(k, 0.0) for k in w_keys] for r in records]) if w_keys
         else np.zeros((len(records), 0)))
    busiest = [w_keys[j] for j in np.argsort(-w.std(axis=0))[:max_weights]] if w_keys else []
    fig, axes = plt.subplots(3, 1, figsize=(12, 9), sharex=True)
    ax = axes[0]
    for k in au_keys:
        v = np.array([r["aus"].get(k, 0.0) for r in records])
        if v.max() > 0.02:
            ax.plot(t, v, label=k, lw=1)
    ax.set_ylabel("AU weight")
    ax.set_ylim(-0.02, 1.02)
    ax.legend(ncol=6, fontsize=7, loc="upper right")
    ax = axes[1]
    index = [r.get("i", n) for n, r in enumerate(records)]
    for k in busiest:
        (line,) = ax.plot(t, w[:, w_keys.index(k)], label=k, lw=1)
        if reference:
            ref = np.array([reference.get(i, {}).get(k, np.nan) for i in index], dtype=float)
            if np.isfinite(ref).any():
                ax.plot(t, ref, "--", color=line.get_color(), lw=0.8, label=f"{k} (reference)")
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
    for a in axes:                                   # shade frames without a face
        for i in np.flatnonzero(~face):
            a.axvspan(t[i] - 0.5 / 30, t[i] + 0.5 / 30, color="0.9", lw=0)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    try:
        fig.savefig(os.fspath(path), dpi=100)
    except OSError as err:
        raise ConfigError("--plot", str(path), f"a writable image path ({err.strerror})") from err
    finally:
        plt.close(fig)
