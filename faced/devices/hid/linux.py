"""Linux facts the gamepad adapter needs: hidraw permissions and USB Xbox pads.

Consumes: paths under /dev and /sys (a test passes its own ``sys_root``).  Emits: plain
dicts and messages.  Standard library only; no hidapi.
"""

from __future__ import annotations

import os
from typing import Any
from pathlib import Path

__all__ = ["UDEV_RULE", "SERVICE_GROUP", "permission_message", "hidraw_access", "xbox_usb_devices",
           "xbox_usb_message"]

#: The udev rule that grants the service's group access to game controllers' hidraw nodes.
UDEV_RULE = "systemd/70-faced-hidraw.rules"
SERVICE_GROUP = "faced"


def permission_message(path: str, name: str) -> str:
    """What to do when a hidraw node cannot be opened for lack of permission."""
    return (f"permission denied opening {path} ({name}): hidraw nodes are root-only by default. "
            f"Install the udev rule {UDEV_RULE} (sudo cp {UDEV_RULE} /etc/udev/rules.d/ && "
            f"sudo udevadm control --reload && sudo udevadm trigger), which gives the group "
            f"'{SERVICE_GROUP}' read/write access, and run faced as a member of '{SERVICE_GROUP}' "
            f"(sudo usermod -aG {SERVICE_GROUP} $USER, then log in again)")


def hidraw_access(path: str) -> str:
    """``"ok"``, ``"denied"`` or ``"unknown"`` (not a /dev node, e.g. a libusb path)."""
    if not path.startswith("/dev/"):
        return "unknown"
    if not os.path.exists(path):
        return "unknown"
    return "ok" if os.access(path, os.R_OK | os.W_OK) else "denied"


def _read(p: Path) -> str:
    try:
        return p.read_text().strip()
    except OSError:
        return ""


def xbox_usb_devices(sys_root: str | Path = "/sys") -> list[dict]:
    """Xbox pads plugged in over USB: vendor 045e with a vendor-specific interface of
    subclass 0x47 (Xbox One / Series, GIP) or 0x5d (Xbox 360).  They are driven by the
    kernel's xpad driver and are not HID devices, so hidapi never lists them."""
    base = Path(sys_root) / "bus" / "usb" / "devices"
    found: list[dict[str, Any]] = []
    if not base.is_dir():
        return found
    for dev in sorted(base.iterdir()):
        if _read(dev / "idVendor").lower() != "045e":
            continue
        for intf in sorted(dev.glob(f"{dev.name}:*")):
            if _read(intf / "bInterfaceClass").lower() == "ff" and \
                    _read(intf / "bInterfaceSubClass").lower() in ("47", "5d"):
                found.append({"vendor_id": 0x045E, "product_id": int(_read(dev / "idProduct") or "0", 16),
                              "product": _read(dev / "product") or "Xbox controller",
                              "sysfs": str(dev), "bus": "usb", "supported": False,
                              "note": xbox_usb_message(_read(dev / "product") or "Xbox controller")})
                break
    return found


def xbox_usb_message(product: str = "Xbox controller") -> str:
    return (f"{product} is connected over USB, where Linux drives it with the xpad driver (not HID), "
            f"so hidapi cannot read it. Pair it over Bluetooth instead (it is then a HID device and "
            f"faced reads it with the xbox-bt profile), or use a HID pad (DualShock 4, DualSense, "
            f"Switch Pro, any class-compliant gamepad). Without a pad, steer the rig with "
            f"'faced ctl rig point X Y' or OSC /faced/rig/point")
