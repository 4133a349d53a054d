"""The data that flows from sources into the fusion: partial frames (samples).

Pure module (numpy only).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from faced import channels


@dataclass(slots=True)
class Sample:
    """A partial frame from one source.

    ``values`` and ``mask`` are vectors of length ``channels.N_CHANNELS``; only the
    channels where ``mask`` is True are meaningful.  ``t`` is the time the data was
    captured, on the clock the runtime uses (``time.monotonic()`` in the daemon, a fake
    clock in tests).  ``confidence`` in [0, 1] scales the source's layer weight (a
    tracker that loses the face reports a low confidence and fades out).
    ``extra`` carries source-specific details for status and offline output (AU values,
    rig influence, lip-sync energies); the fusion ignores it.
    """

    values: np.ndarray
    mask: np.ndarray
    t: float
    confidence: float = 1.0
    extra: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def from_weights(cls, weights: dict[str, float], t: float, confidence: float = 1.0,
                     extra: dict[str, Any] | None = None) -> Sample:
        """Build a sample from ``{channel name: value}`` (names canonicalised)."""
        values, mask = channels.vector(weights)
        return cls(values, mask, t, confidence, extra or {})

    def as_dict(self) -> dict[str, float]:
        """``{canonical channel name: value}`` for the channels this sample covers."""
        idx = np.flatnonzero(self.mask)
        return {channels.CHANNEL_NAMES[i]: float(self.values[i]) for i in idx}


@dataclass(slots=True)
class FusedFrame:
    """One published frame: the fusion's output plus sequence and timestamps.

    ``values`` is a full channel vector; ``covered`` says which channels some active
    source drove (gaze is only published when covered).  ``drivers`` maps each region to
    the name of the source that drove it (None when nothing did), ``alphas`` each
    source's current layer strength in [0, 1].  ``t`` is Unix seconds at publish,
    ``mono`` the monotonic tick time (publish time).  ``extra`` holds per-source details (rig point,
    lip-sync energies) that sinks may publish.
    """

    seq: int
    t: float
    mono: float
    values: np.ndarray
    covered: np.ndarray
    drivers: dict[str, str | None]
    alphas: dict[str, float]
    extra: dict[str, Any] = field(default_factory=dict)
    #: monotonic capture time of the newest captured sample first published in this
    #: frame (a webcam frame, an audio block, a VMC packet), None when it carries none
    capture_mono: float | None = None

    @property
    def delay_ms(self) -> float | None:
        """Capture -> publish delay of ``capture_mono``, in milliseconds."""
        return None if self.capture_mono is None else (self.mono - self.capture_mono) * 1000.0

    def weights(self) -> dict[str, float]:
        """``{ARKit name: weight}`` for all 52 blendshapes."""
        v = self.values
        return {name: float(v[i]) for i, name in enumerate(channels.ARKIT_NAMES)}

    @property
    def head(self) -> tuple[float, float, float]:
        """(yaw, pitch, roll) in degrees."""
        h = self.values[channels.HEAD_SLICE]
        return (float(h[0]), float(h[1]), float(h[2]))

    @property
    def gaze_known(self) -> bool:
        c = self.covered
        g = channels.GAZE_SLICE.start
        return bool(c[g] or c[g + 1] or c[g + 2] or c[g + 3])


__all__ = ["Sample", "FusedFrame"]
