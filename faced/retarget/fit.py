"""Learn a non-negative AU -> ARKit mapping from paired data (the paper's future work).

Consumes per-frame AU vectors (n, k) (order :data:`faced.retarget.action_units.AU_KEYS`)
and target weights (n, m) for m ARKit channels, for example MediaPipe's learned
blendshapes on the same video; frames where either is missing are dropped.  Emits a
:class:`faced.retarget.mapping.Mapping` whose coefficients solve, per target channel,

    min || A c + b 1 - y ||_2   subject to  c >= 0, b >= 0

with ``scipy.optimize.nnls`` (the bias column is optional), and the fit quality per
channel (R^2 and RMSE on the training frames).  Coefficients below ``min_coef`` are
dropped so the table stays sparse; AUs whose range over the frames is below ``min_range``
are left out (NNLS could give a near-constant column any coefficient).  Pure numpy/scipy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from faced import channels
from faced.errors import ConfigError
from faced.retarget.action_units import AU_KEYS
from faced.retarget.mapping import Mapping

__all__ = ["FitResult", "fit_mapping"]


@dataclass(frozen=True)
class FitResult:
    """The fitted mapping, the frames used, and R^2 / RMSE per target channel."""

    mapping: Mapping
    frames: int
    r2: dict[str, float]
    rmse: dict[str, float]


def fit_mapping(aus: np.ndarray, targets: np.ndarray, target_names: list[str] | tuple[str, ...],
                *, au_keys: tuple[str, ...] = AU_KEYS, bias: bool = True, min_coef: float = 1e-3,
                name: str = "fitted", description: str = "", min_frames: int = 10,
                min_range: float = 0.02) -> FitResult:
    """Fit the non-negative mapping (see the module docstring).

    Raises ConfigError for mismatched shapes, unknown channel names, or fewer than
    ``min_frames`` usable frames.
    """
    from scipy.optimize import nnls

    a = np.asarray(aus, dtype=float)
    y = np.asarray(targets, dtype=float)
    if a.ndim != 2 or a.shape[1] != len(au_keys):
        raise ConfigError("aus", a.shape, f"an (n, {len(au_keys)}) array of AU values")
    if y.ndim != 2 or y.shape[0] != a.shape[0] or y.shape[1] != len(target_names):
        raise ConfigError("targets", y.shape, f"an ({a.shape[0]}, {len(target_names)}) array of target weights")
    names = []
    for n in target_names:
        c = channels.canonical(n)
        if c is None or c not in channels.ARKIT_NAMES:
            raise ConfigError("targets", n, "ARKit blendshape names")
        names.append(c)
    good = np.isfinite(a).all(axis=1) & np.isfinite(y).all(axis=1)
    a, y = a[good], y[good]
    if a.shape[0] < min_frames:
        raise ConfigError("frames", int(a.shape[0]), f"at least {min_frames} frames with both AUs and targets")
    # AUs that barely move in this recording carry no information: leaving them in lets
    # NNLS give a near-zero column any coefficient
    live = np.ptp(a, axis=0) > min_range
    a = np.where(live, a, 0.0)
    design = np.hstack([a, np.ones((a.shape[0], 1))]) if bias else a
    table: dict[str, dict[str, float]] = {}
    offsets: dict[str, float] = {}
    r2: dict[str, float] = {}
    rmse: dict[str, float] = {}
    for j, out in enumerate(names):
        coef, _ = nnls(design, y[:, j])
        coef = np.where(coef >= min_coef, coef, 0.0)
        pred = design @ coef
        res = y[:, j] - pred
        var = float(((y[:, j] - y[:, j].mean()) ** 2).sum())
        r2[out] = 1.0 - float((res ** 2).sum()) / var if var > 0 else (1.0 if not res.any() else 0.0)
        rmse[out] = float(np.sqrt((res ** 2).mean()))
        terms = {k: float(c) for k, c in zip(au_keys, coef[:len(au_keys)]) if c > 0}
        if terms:
            table[out] = terms
        if bias and coef[-1] > 0:
            offsets[out] = float(coef[-1])
    if not table:
        raise ConfigError("targets", names, "targets that some AU explains (every fitted coefficient was 0)")
    return FitResult(Mapping(name, table, offsets, description), int(a.shape[0]), r2, rmse)
