"""Discovering V4L2 cameras without streaming from them: a non-blocking open and one
``VIDIOC_QUERYCAP`` ioctl per ``/dev/video*`` node (never hangs).

Consumes device paths; emits ``{"path", "name", "capture", "driver", ...}`` maps
(:func:`list_cameras`, :func:`query_device`) and the first capture device
(:func:`first_camera`).  :func:`parse_querycap` is the pure decoder of the ioctl's
104-byte ``struct v4l2_capability``.
"""

from __future__ import annotations

import errno
import fcntl
import glob
import os
import struct
from pathlib import Path
from typing import Any

from faced.devices.frames import _natural_key
from faced.errors import DeviceError

__all__ = ["VIDIOC_QUERYCAP", "first_camera", "list_cameras", "parse_querycap", "query_device"]

#: VIDIOC_QUERYCAP = _IOR('V', 0, struct v4l2_capability) (104 bytes).
VIDIOC_QUERYCAP = 0x80685600
_QUERYCAP = struct.Struct("<16s32s32sIII12x")
V4L2_CAP_VIDEO_CAPTURE = 0x00000001
V4L2_CAP_VIDEO_CAPTURE_MPLANE = 0x00001000
V4L2_CAP_DEVICE_CAPS = 0x80000000


def parse_querycap(raw: bytes) -> dict[str, Any]:
    """Decode a ``struct v4l2_capability`` (104 bytes) into driver, card, bus, version,
    capabilities, device_caps and ``capture`` (the node delivers video frames)."""
    if len(raw) < _QUERYCAP.size:
        raise DeviceError(f"v4l2_capability must be {_QUERYCAP.size} bytes, got {len(raw)}")
    driver, card, bus, version, caps, dev_caps = _QUERYCAP.unpack_from(raw)
    effective = dev_caps if caps & V4L2_CAP_DEVICE_CAPS else caps

    def text(b: bytes) -> str:
        return b.split(b"\0", 1)[0].decode("utf-8", "replace")

    return {
        "driver": text(driver), "card": text(card), "bus": text(bus),
        "version": f"{version >> 16}.{(version >> 8) & 0xFF}.{version & 0xFF}",
        "capabilities": caps, "device_caps": dev_caps,
        "capture": bool(effective & (V4L2_CAP_VIDEO_CAPTURE | V4L2_CAP_VIDEO_CAPTURE_MPLANE)),
    }


def query_device(path: str) -> dict[str, Any]:
    """``{"path", "name", "capture", "driver", ...}`` for one /dev/video node, or with an
    ``"error"`` key when it cannot be queried.  Opens non-blocking; never streams."""
    info: dict[str, Any] = {"path": path, "name": "", "capture": False}
    node = os.path.basename(path)
    try:
        info["name"] = Path(f"/sys/class/video4linux/{node}/name").read_text().strip()
    except OSError:
        pass
    try:
        fd = os.open(path, os.O_RDWR | os.O_NONBLOCK)
    except OSError as err:
        info["error"] = f"{err.strerror} ({errno.errorcode.get(err.errno or 0, err.errno)})"
        return info
    try:
        buf = bytearray(_QUERYCAP.size)
        fcntl.ioctl(fd, VIDIOC_QUERYCAP, buf, True)
        info.update(parse_querycap(bytes(buf)))
        info["name"] = info["name"] or info["card"]
    except OSError as err:
        info["error"] = f"VIDIOC_QUERYCAP failed: {err.strerror} (not a V4L2 device?)"
    finally:
        os.close(fd)
    return info


def list_cameras(pattern: str = "/dev/video*") -> list[dict[str, Any]]:
    """Every V4L2 node matching ``pattern`` with what :func:`query_device` says, in
    number order.  Capture devices have ``capture`` True (the metadata nodes that
    UVC cameras also create do not)."""
    nodes = sorted(glob.glob(pattern), key=lambda p: _natural_key(Path(p)))
    return [query_device(p) for p in nodes]


def first_camera(pattern: str = "/dev/video*") -> str | None:
    """The path of the first capture-capable camera, or None."""
    for cam in list_cameras(pattern):
        if cam.get("capture"):
            return cam["path"]
    return None
