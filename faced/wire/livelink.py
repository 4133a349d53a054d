"""Live Link Face UDP packet encoder (Unreal Engine's iPhone face stream).

Pure code (standard library and numpy).  Consumes faced channel vectors (59 values, see
:mod:`faced.channels`) and emits the bytes of one Live Link Face datagram; the layout is
documented in protocol/livelink.md: version byte 6, device id and subject name as
length-prefixed UTF-8, frame time (frame number, sub-frame, rate numerator and
denominator), a curve count of 61 and 61 big-endian float32 values (52 ARKit weights,
head yaw/pitch/roll, left and right eye yaw/pitch/roll).
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from typing import Literal

import numpy as np

from faced import channels
from faced.errors import ProtocolError

__all__ = ["PACKET_VERSION", "DEFAULT_PORT", "ARKIT_CURVES", "ROTATION_CURVES", "CURVE_NAMES", "N_CURVES",
           "CURVE_CHANNELS", "MAX_STRING_BYTES", "UNREAL_MAX_PACKET", "MAX_NAMES_BYTES", "FrameTime", "frame_time",
           "LiveLinkEncoder"]

PACKET_VERSION = 6
DEFAULT_PORT = 11111

#: The 61 Live Link curve names, in packet order.
ARKIT_CURVES: tuple[str, ...] = tuple(n[0].upper() + n[1:] for n in channels.ARKIT_NAMES)
ROTATION_CURVES: tuple[str, ...] = (
    "HeadYaw", "HeadPitch", "HeadRoll",
    "LeftEyeYaw", "LeftEyePitch", "LeftEyeRoll",
    "RightEyeYaw", "RightEyePitch", "RightEyeRoll",
)
CURVE_NAMES: tuple[str, ...] = ARKIT_CURVES + ROTATION_CURVES
N_CURVES = len(CURVE_NAMES)

#: For each curve, the faced channel it carries (None: always 0, the eye rolls).
CURVE_CHANNELS: tuple[str | None, ...] = channels.ARKIT_NAMES + (
    "headYaw", "headPitch", "headRoll",
    "eyeYawLeft", "eyePitchLeft", None,
    "eyeYawRight", "eyePitchRight", None,
)

AngleUnit = Literal["radians", "degrees", "normalized"]
_ANGLE_SCALE: dict[str, float] = {"radians": math.pi / 180.0, "degrees": 1.0, "normalized": 1.0 / 180.0}
MAX_STRING_BYTES = 1024
#: Unreal's receive buffer for one packet (AppleARKitLiveLinkSource.cpp, version 6:
#: MAX_BLEND_SHAPE_PACKET_SIZE = 1 version byte + 16 (FQualifiedFrameTime) + 1 count +
#: 61 x 4 curves + 2 x 256 TCHARs (2 bytes each) for subject name and device id).  A
#: longer datagram is cut to this size and the packet fails to parse: Unreal drops it
#: without a word.
UNREAL_MAX_PACKET = 1 + 16 + 1 + 4 * 61 + 2 * 256 * 2
#: The bytes left for device id + subject name: a packet is 270 bytes plus both.
MAX_NAMES_BYTES = UNREAL_MAX_PACKET - 270

_TIME_AND_COUNT = struct.Struct(">ifiiB")
_TAIL_SIZE = _TIME_AND_COUNT.size + 4 * N_CURVES


@dataclass(frozen=True, slots=True)
class FrameTime:
    """A Live Link qualified frame time: frame number + sub-frame at num/den frames per second."""

    frame: int
    subframe: float
    rate_num: int
    rate_den: int


def frame_time(seconds_of_day: float, rate_num: int = 60, rate_den: int = 1) -> FrameTime:
    """The timecode of ``seconds_of_day`` (seconds since midnight) at ``rate_num/rate_den`` fps."""
    if rate_num < 1 or rate_den < 1:
        raise ProtocolError(f"frame rate {rate_num}/{rate_den}: numerator and denominator must be >= 1")
    frames = max(0.0, seconds_of_day) * rate_num / rate_den
    whole = math.floor(frames)
    sub = frames - whole
    if sub >= 1.0:  # float rounding at the edge
        whole, sub = whole + 1, 0.0
    return FrameTime(int(whole), float(sub), rate_num, rate_den)


def _string(value: str, field: str) -> bytes:
    raw = value.encode("utf-8")
    if not raw or len(raw) > MAX_STRING_BYTES:
        raise ProtocolError(f"Live Link {field} {value!r}: must be 1..{MAX_STRING_BYTES} UTF-8 bytes")
    return struct.pack(">i", len(raw)) + raw


class LiveLinkEncoder:
    """Encodes faced channel vectors as Live Link Face datagrams.

    The header (version, device id, subject name) and the channel index table are built
    once at construction; :meth:`encode` packs only the frame time and the 61 floats.
    """

    def __init__(self, device_id: str = "faced", subject_name: str = "faced",
                 angle_unit: AngleUnit = "radians") -> None:
        if angle_unit not in _ANGLE_SCALE:
            raise ProtocolError(f"angle_unit {angle_unit!r}: allowed: " + ", ".join(_ANGLE_SCALE))
        self.header = bytes([PACKET_VERSION]) + _string(device_id, "device id") + _string(subject_name, "subject name")
        present = [i for i, ch in enumerate(CURVE_CHANNELS) if ch is not None]
        self._curve_index = np.asarray(present, dtype=np.intp)
        self._channel_index = np.asarray([channels.INDEX[str(CURVE_CHANNELS[i])] for i in present], dtype=np.intp)
        scale = np.ones(N_CURVES)
        scale[channels.N_ARKIT:] = _ANGLE_SCALE[angle_unit]
        self._scale = scale
        self._gaze_curves = np.asarray([CURVE_NAMES.index(n) for n in
                                        ("LeftEyeYaw", "LeftEyePitch", "RightEyeYaw", "RightEyePitch")])
        self.size = len(self.header) + _TAIL_SIZE

    def curves(self, values: np.ndarray, gaze_known: bool = True) -> np.ndarray:
        """The 61 curve values (float64) for a 59-channel vector."""
        v = np.asarray(values, dtype=np.float64)
        if v.shape != (channels.N_CHANNELS,):
            raise ProtocolError(f"channel vector of shape {v.shape}: expected ({channels.N_CHANNELS},)")
        out = np.zeros(N_CURVES)
        out[self._curve_index] = v[self._channel_index]
        out *= self._scale
        if not gaze_known:
            out[self._gaze_curves] = 0.0
        out[~np.isfinite(out)] = 0.0
        return out

    def encode(self, values: np.ndarray, ft: FrameTime, gaze_known: bool = True) -> bytes:
        """One datagram for a 59-channel vector at frame time ``ft``."""
        curves = self.curves(values, gaze_known)
        return b"".join((self.header,
                         _TIME_AND_COUNT.pack(ft.frame, ft.subframe, ft.rate_num, ft.rate_den, N_CURVES),
                         curves.astype(">f4").tobytes()))
