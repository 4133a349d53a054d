"""Priority fusion of partial frames, modelled on engine animation layers.

Pure code: no I/O, no clock of its own (``step`` takes ``now``), numpy only.

Consumes, per tick, the newest :class:`Sample` of each source (or None) and emits the
fused channel vector, the mask of channels some layer drove, which source drove each
region and every layer's current strength.

Rules:

* Every layer has a priority, a mode (``override`` or ``additive``), a weight in [0, 1],
  a channel mask, ``fade_ms`` and ``stale_ms``.
* A layer is *active* when it is enabled and its newest sample is at most ``stale_ms``
  old.  Its target strength is ``weight * confidence`` when active, else 0.  The
  strength moves linearly toward the target at ``1000 / fade_ms`` per second, so a source
  that appears fades in and one that goes quiet or stale fades out (holding its last
  values meanwhile) - switching sources never pops.  ``fade_ms == 0`` switches at once.
* Layers are composited from the lowest priority to the highest (ties keep config
  order).  On the channels a layer covers (its mask AND its sample's mask):
  ``override``: ``out = out + (v - out) * a`` (at full strength the highest-priority
  active layer wins the channel); ``additive``: ``out = out + v * a``, then clamped to the
  channel's range (weights [0, 1]).  ``audiovisual`` (lip-sync over the webcam's mouth):
  :func:`faced.core.avfusion.fuse_layer` combines the layer with what is below by their
  confidences, also while the layer's strength is 0 (silence damps the camera).
* The driver of a region is the highest-priority override layer with non-zero strength
  that covers any channel of the region (an additive layer drives a region only when no
  override layer does).
"""

from __future__ import annotations

import math
import operator
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import numpy as np

from faced import channels
from faced.core import avfusion
from faced.core.frame import Sample
from faced.schema import opt

_N = channels.N_CHANNELS
_N_REGIONS = len(channels.REGION_NAMES)
_REGION_ONEHOT = np.zeros((_N_REGIONS, _N))
_REGION_ONEHOT[channels.REGION_OF, np.arange(_N)] = 1.0
_LOWER, _UPPER = channels.LOWER, channels.UPPER
_OVERRIDE, _ADDITIVE, _AUDIOVISUAL = 0, 1, 2
_MODES = {"override": _OVERRIDE, "additive": _ADDITIVE, "audiovisual": _AUDIOVISUAL}
#: numpy's clip ufunc: one call where np.maximum + np.minimum make two (np.clip itself
#: adds Python-level checks per call); the same values, NaN passed through as they do
_clip: Any = getattr(np, "_core", np).umath.clip


@dataclass(frozen=True)
class Layer:
    """One fusion layer: a source's place in the stack.  The one layer type: the config's
    ``[sources.NAME]`` layer keys, ``source.set`` and status all use it, times in ms."""

    name: str
    enabled: bool = opt(True, "start this source")
    priority: int = opt(0, "higher wins per channel", min=-1000, max=1000)
    mode: Literal["override", "additive", "audiovisual"] = opt(
        "override", "override replaces lower layers; additive adds, clamped to [0, 1]; audiovisual "
        "(lipsync: mouth and jaw) fuses with the webcam's mouth by their confidences")
    weight: float = opt(1.0, "layer strength", min=0.0, max=1.0)
    mask: tuple[str, ...] = opt(("all",), "regions or channels this layer may drive; '!name' removes")
    fade_ms: float = opt(250.0, "fade-in/out time when the source becomes active or inactive",
                         min=0.0, max=60000.0)
    stale_ms: float = opt(500.0, "a sample older than this counts as inactive", min=1.0, max=3.6e6)
    #: the resolved mask (a bool per channel); derived from ``mask``
    channel_mask: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.mode not in ("override", "additive", "audiovisual"):
            raise ValueError(f"layer {self.name}: mode must be 'override', 'additive' or 'audiovisual', "
                             f"got {self.mode!r}")
        for key, lo, hi in (("weight", 0.0, 1.0), ("fade_ms", 0.0, 60000.0), ("stale_ms", 1.0, 3.6e6)):
            v = getattr(self, key)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and lo <= v <= hi):
                raise ValueError(f"layer {self.name}: {key} must be in [{lo:g}, {hi:g}], got {v!r}")
        object.__setattr__(self, "mask", tuple(self.mask))
        object.__setattr__(self, "channel_mask", channels.mask_for(list(self.mask), f"sources.{self.name}.mask"))

    @property
    def fade_s(self) -> float:
        return self.fade_ms / 1000.0

    @property
    def stale_s(self) -> float:
        return self.stale_ms / 1000.0

    def settings(self) -> dict[str, object]:
        """The layer's settings as plain data (status, control replies)."""
        return {"priority": self.priority, "mode": self.mode, "weight": self.weight, "mask": list(self.mask),
                "fade_ms": self.fade_ms, "stale_ms": self.stale_ms, "enabled": self.enabled}


#: the layer keys a config table or ``source.set`` may give
LAYER_KEYS = ("enabled", "priority", "mode", "weight", "mask", "fade_ms", "stale_ms")


class _LayerState:
    """A layer's fade state and what its blend needs, prepared: the effective mask (the
    layer's AND the sample's, as bools and floats, with the regions it touches) while
    both mask arrays hold, and ``(1 - w, values * w)`` with ``w = alpha * mask`` while
    alpha and the values array hold (a sample's arrays are not changed once made; a
    constant source reuses its arrays tick after tick)."""

    __slots__ = ("alpha", "b_alpha", "b_values", "full", "keep", "key_layer", "key_sample", "last_t", "m",
                 "mask", "mf", "touched", "values", "vw", "w")

    def __init__(self) -> None:
        self.alpha = 0.0
        self.values = np.zeros(_N)
        self.mask = np.zeros(_N, dtype=bool)
        self.last_t: float | None = None
        self.key_layer: np.ndarray | None = None
        self.key_sample: np.ndarray | None = None
        self.b_alpha = -1.0
        self.b_values: np.ndarray | None = None
        self.keep = self.vw = self.values

    def effective(self, layer_mask: np.ndarray) -> None:
        """Recompute the effective mask (called when either mask array changed)."""
        self.key_layer, self.key_sample = layer_mask, self.mask
        self.m = layer_mask & self.mask
        self.mf = self.m.astype(float)
        self.touched = np.flatnonzero(_REGION_ONEHOT @ self.mf).tolist()
        self.full = bool(self.m.all())
        self.b_alpha = -1.0

    def blend(self, a: float) -> None:
        """Recompute ``keep = 1 - w`` and ``vw = values * w`` for strength ``a``; while
        the strength holds (a source with new values each tick at full weight), only
        ``vw``."""
        if a != self.b_alpha:
            w = self.w = self.mf * a
            self.keep = 1.0 - w
            self.b_alpha = a
        self.vw = self.values * self.w
        self.b_values = self.values


@dataclass(slots=True)
class FusionResult:
    """One step's output.  ``drivers``, ``alphas`` and ``active`` are shared with the
    following steps' results for as long as they stay the same: read them, never change
    them."""

    values: np.ndarray
    covered: np.ndarray
    drivers: dict[str, str | None]
    alphas: dict[str, float]
    active: dict[str, bool]


class Fusion:
    """Stateful compositor; see the module docstring for the rules."""

    def __init__(self, layers: list[Layer] | tuple[Layer, ...] = ()) -> None:
        self._layers: list[Layer] = []
        self._order: list[int] = []
        self._state: dict[str, _LayerState] = {}
        self._last_now: float | None = None
        self._cov_masks: list[np.ndarray] = []
        self._cov = np.zeros(_N, dtype=bool)
        self._cov.flags.writeable = False
        self.set_layers(list(layers))

    @property
    def layers(self) -> tuple[Layer, ...]:
        return tuple(self._layers)

    def set_layers(self, layers: list[Layer]) -> None:
        """Replace the layer stack; layers that keep their name keep their fade state."""
        names = [layer.name for layer in layers]
        if len(set(names)) != len(names):
            raise ValueError(f"duplicate layer names: {names}")
        self._layers = list(layers)
        self._names = names
        self._order = sorted(range(len(layers)), key=lambda i: (layers[i].priority, i))
        self._state = {n: self._state.get(n) or _LayerState() for n in names}
        # what step needs of each layer, in compositing order, read once here
        self._drew: list[tuple[int, int, list[int]]] | None = None   # the driver map's inputs
        self._drivers: dict[str, str | None] = {}
        self._alphas: dict[str, float] = {}
        self._active: dict[str, bool] = {}
        self._plan = [(i, lay.name, self._state[lay.name], lay.enabled, lay.stale_s, lay.fade_s, float(lay.weight),
                       _MODES[lay.mode], lay.channel_mask) for i, lay in ((i, layers[i]) for i in self._order)]

    def update_layer(self, name: str, **changes: Any) -> Layer:
        """Change one layer's settings (priority, weight, mask, enabled...)."""
        for i, layer in enumerate(self._layers):
            if layer.name == name:
                new = replace(layer, **changes)
                layers = list(self._layers)
                layers[i] = new
                self.set_layers(layers)
                return new
        raise KeyError(name)

    def _covered(self, masks: list[np.ndarray]) -> np.ndarray:
        """The union of the layers' effective masks, read-only; the same array while the
        same mask arrays take part (they change when a source changes its mask)."""
        prev = self._cov_masks
        if len(masks) != len(prev) or not all(map(operator.is_, masks, prev)):
            cov = np.zeros(_N, dtype=bool)
            for m in masks:
                np.logical_or(cov, m, out=cov)
            cov.flags.writeable = False
            self._cov, self._cov_masks = cov, masks
        return self._cov

    def step(self, now: float, samples: dict[str, Sample | None]) -> FusionResult:
        dt = 0.0 if self._last_now is None else max(0.0, now - self._last_now)
        self._last_now = now
        out = np.zeros(_N)
        masks: list[np.ndarray] = []
        drew: list[tuple[int, int, list[int]]] = []   # (layer index, mode, regions) of each layer that drew
        alphas: dict[str, float] = {}
        active: dict[str, bool] = {}
        get = samples.get
        multiply, add, clip = np.multiply, np.add, _clip
        for i, name, st, enabled, stale_s, fade_s, weight, mode, channel_mask in self._plan:
            sample = get(name)
            is_active = enabled and sample is not None and (now - sample.t) <= stale_s
            if is_active:
                assert sample is not None
                if sample.values is not st.values or sample.t != st.last_t:
                    st.values = sample.values
                    st.mask = sample.mask
                    st.last_t = sample.t
                conf = float(sample.confidence)
                target = weight if conf >= 1.0 else weight * conf if conf > 0.0 else 0.0
            else:
                target = 0.0
            a = st.alpha
            if fade_s <= 0.0:
                a = target
            elif a < target:
                a = min(target, a + dt / fade_s)
            elif a > target:
                a = max(target, a - dt / fade_s)
            st.alpha = a
            alphas[name] = a
            active[name] = is_active
            audiovisual = mode == _AUDIOVISUAL and is_active
            if a <= 0.0 and not audiovisual:
                continue
            if st.key_layer is not channel_mask or st.key_sample is not st.mask:
                st.effective(channel_mask)
            if audiovisual:                             # lip-sync x webcam (core/avfusion.py)
                out = avfusion.fuse_layer(out, sample, st.m, a, samples)  # type: ignore[arg-type]
                masks.append(st.m)
                continue
            touched = st.touched
            if not touched:
                continue
            if mode == _OVERRIDE:
                if a >= 1.0:
                    if st.full:
                        out = st.values.copy()
                    else:
                        np.copyto(out, st.values, where=st.m)
                else:
                    if a != st.b_alpha or st.values is not st.b_values:
                        st.blend(a)
                    multiply(out, st.keep, out)
                    add(out, st.vw, out)
                drew.append((i, _OVERRIDE, touched))
            else:
                if a != st.b_alpha or st.values is not st.b_values:
                    st.blend(a)
                add(out, st.vw, out)
                clip(out, _LOWER, _UPPER, out)
                drew.append((i, _ADDITIVE, touched))
            masks.append(st.m)
        clip(out, _LOWER, _UPPER, out)
        if drew != self._drew:
            self._drew = drew
            self._drivers = self._driver_map(drew)   # a new map: the old one stays as it was
        # the same map objects while nothing changes (consumers such as the frame encoder
        # then reuse what they made of them); a result's maps are never changed afterwards
        if alphas != self._alphas:
            self._alphas = alphas
        if active != self._active:
            self._active = active
        return FusionResult(out, self._covered(masks), self._drivers, self._alphas, self._active)

    def _driver_map(self, drew: list[tuple[int, int, list[int]]]) -> dict[str, str | None]:
        """Per region, the highest override layer that drew on it, else the highest additive one."""
        drv_over = [-1] * _N_REGIONS
        drv_add = [-1] * _N_REGIONS
        for i, mode, touched in drew:
            d = drv_over if mode == _OVERRIDE else drv_add
            for r in touched:
                d[r] = i
        names = self._names
        return {r: (names[o] if o >= 0 else (names[d] if d >= 0 else None))
                for r, o, d in zip(channels.REGION_NAMES, drv_over, drv_add)}


__all__ = ["Fusion", "FusionResult", "Layer", "LAYER_KEYS"]
