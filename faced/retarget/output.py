"""The pipeline's last stage: smoothed AUs, head angles and gaze -> one RetargetResult.

Consumes per frame the filtered vector (AUs then yaw, pitch, roll), the face presence
strength, the smoothed learned blendshapes (or None) and the smoothed gaze angles; emits
the :class:`RetargetResult` with the weights both as a dict and as an ARKit-ordered array
(``arkit``, NaN for channels not driven).  Everything that does not change per frame (the
mapping's output indices, the head scale, offsets and limits) is prepared at construction.
Pure module (numpy; the mapping runs in the C kernel of :mod:`._kernel` when it is built).
"""

from __future__ import annotations

import math

import numpy as np

from faced import channels
from faced.retarget import _kernel
from faced.retarget import action_units as au
from faced.retarget.gaze import LOOK_NAMES, look_weights
from faced.retarget.learned import LearnedChannels
from faced.retarget.mapping import CompiledMapping
from faced.retarget.options import RetargetOptions
from faced.retarget.pose import euler_to_quat
from faced.retarget.types import RetargetResult

__all__ = ["ResultBuilder"]

_N = au.N_AUS
_LOOK_IDX = np.array([channels.ARKIT_NAMES.index(n) for n in LOOK_NAMES], dtype=int)


def _arkit_index(names: tuple[str, ...]) -> np.ndarray:
    return np.array([channels.ARKIT_NAMES.index(n) for n in names], dtype=int)


class ResultBuilder:
    """Builds the frame's :class:`RetargetResult` (module doc)."""

    def __init__(self, options: RetargetOptions, mapping: CompiledMapping, learned: LearnedChannels | None,
                 kernel: bool = True) -> None:
        self._map = mapping
        self._map_idx = _arkit_index(mapping.names)
        self._learned = learned
        self._learned_idx = _arkit_index(learned.names) if learned is not None else _arkit_index(())
        p = options.pose
        self._scale = tuple(float(v) for v in p.scale)
        self._offset = tuple(float(v) for v in p.offset)
        self._limit = tuple(float(v) for v in p.limits)
        self._look_max = options.gaze.look_max
        self._nan = np.full(channels.N_ARKIT, np.nan)
        lin = mapping.linear
        self._rest_w = np.clip(lin.bias, lin.lo, lin.hi)     # the weights at rest (a fade's end)
        self._kern = _kernel.kernels() if kernel and lin.matrix.shape[1] == _N else None
        if self._kern is not None:      # the kernel's buffers (the mapping's arrays kept as they are)
            self._kx = np.zeros(_N + 3)
            self._kmapped = np.zeros(mapping.n)
            self._karkit = self._nan.copy()
            self._kmat = np.ascontiguousarray(lin.matrix, dtype=float)
            self._kbias = np.ascontiguousarray(np.broadcast_to(lin.bias, (mapping.n,)), dtype=float)
            self._kidx = np.ascontiguousarray(self._map_idx, dtype=np.int64)
            self._ksc = np.array([1.0, float(lin.lo), float(lin.hi)])     # strength, lo, hi
            self._kblock = _kernel.Block(self._kx, self._ksc, self._kmat, mapping.n, self._kmat.shape[1],
                                         self._kbias, self._kidx, self._kmapped, self._karkit)

    @property
    def kernel(self) -> bool:
        return self._kern is not None

    def __call__(self, last: np.ndarray, gaze_angles: np.ndarray | None, strength: float, t: float,
                 face: bool, calibrated: bool, note: str) -> RetargetResult:
        """``last``: (N_AUS + 3,) filtered AUs and head angles; ``gaze_angles``: (4,) smoothed
        (yaw, pitch) left then right, or None without gaze."""
        aus = last[:_N]                 # in [0, 1]: AUs are clamped and One Euro is a convex blend
        if strength != 1.0:
            aus = aus * strength
            yaw, pitch, roll = last[_N:_N + 3].tolist()
            aus_list = aus.tolist()
        else:
            aus_list = last.tolist()    # one conversion for the AUs and the head angles (zip
            yaw, pitch, roll = aus_list[_N:_N + 3]      # with AU_KEYS stops at the AUs)
        lrn = self._learned
        arkit: np.ndarray | None = None
        weights: dict[str, float] = {}
        if lrn is None or lrn.last is None or lrn.method != "learned":
            if self._kern is not None:
                np.copyto(self._kx, last)
                self._ksc[0] = strength
                self._kern.output_map(self._kblock.ptr)
                arkit = self._karkit.copy()
                weights = dict(zip(self._map.names, self._kmapped.tolist()))
            else:
                mapped = self._map.apply(last[:_N])
                if strength != 1.0:     # faded towards the rest after the clip (the kernel's rule)
                    mapped = self._rest_w + strength * (mapped - self._rest_w)
                arkit = self._nan.copy()
                arkit[self._map_idx] = mapped
                weights = dict(zip(self._map.names, mapped.tolist()))
        if arkit is None:
            arkit = self._nan.copy()
        if lrn is not None and lrn.last is not None:
            scores = lrn.last * strength
            arkit[self._learned_idx] = scores
            weights.update(zip(lrn.names, scores.tolist()))
        (sy, sp, sr), (oy, op, orr), (ly, lp, lr) = self._scale, self._offset, self._limit
        yaw = min(max(yaw * sy + oy, -ly), ly) * strength
        pitch = min(max(pitch * sp + op, -lp), lp) * strength
        roll = min(max(roll * sr + orr, -lr), lr) * strength
        gaze = None
        if gaze_angles is not None:
            g = gaze_angles.tolist()
            if all(math.isfinite(v) for v in g):
                g = [v * strength for v in g]
                gaze = {"left": (g[0], g[1]), "right": (g[2], g[3])}
                look = look_weights((g[:2], g[2:]), self._look_max)
                weights.update(look)
                arkit[_LOOK_IDX] = list(look.values())
        return RetargetResult(weights=weights, aus=dict(zip(au.AU_KEYS, aus_list)), head=(yaw, pitch, roll),
                              quat=euler_to_quat(yaw, pitch, roll), gaze=gaze, face=face,
                              confidence=float(strength), calibrated=calibrated, t=float(t), note=note,
                              arkit=arkit)
