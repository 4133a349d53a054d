"""The hidapi adapter: enumerate game controllers, open one, read its reports on a thread,
notice when it is unplugged and find it (or another) again.

Consumes: hidapi (PyPI ``hidapi``; imported only in this module).  Emits: raw input
reports (bytes) to a callback, with the :class:`Decoder` for the device; attach, detach
and waiting notices to other callbacks.

hidapi ships two backends on Linux: module ``hidraw`` (the kernel's /dev/hidraw* nodes:
USB and Bluetooth pads, the kernel driver stays bound) and module ``hid`` (libusb: USB
only, detaches the kernel driver).  The adapter uses ``hidraw`` when it is there and
falls back to ``hid``.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from typing import Any

from faced.devices.hid.linux import hidraw_access, permission_message, xbox_usb_devices, xbox_usb_message
from faced.devices.hid.profiles import Decoder, make_decoder, match_profile, switch_init_reports
from faced.errors import DeviceError

__all__ = ["backend", "enumerate_gamepads", "list_gamepads", "parse_selector", "select_device",
           "HidGamepadReader", "GAMEPAD_USAGES"]

log = logging.getLogger("faced.hid")

#: Generic Desktop usages of game controllers: joystick, gamepad.
GAMEPAD_USAGES = (0x04, 0x05)
_BUS = {1: "usb", 2: "bluetooth", 3: "i2c", 4: "spi"}
INSTALL_HINT = "the gamepad needs hidapi: pip install -r requirements/gamepad.txt (PyPI hidapi)"


def backend() -> Any:
    """The hidapi module (``hidraw`` preferred, else ``hid``); DeviceError when absent."""
    try:
        import hidraw as mod  # hidapi's hidraw backend
    except ImportError:
        try:
            import hid as mod  # hidapi's libusb backend
        except ImportError as err:
            raise DeviceError(INSTALL_HINT) from err
    return mod


def _text(v: Any) -> str:
    if isinstance(v, bytes):
        return v.decode("utf-8", "replace")
    return "" if v is None else str(v)


def _describe(d: dict) -> dict:
    vid, pid = int(d.get("vendor_id", 0)), int(d.get("product_id", 0))
    path = _text(d.get("path"))
    bus = d.get("bus_type")
    name = _text(d.get("product_string")) or f"{vid:04x}:{pid:04x}"
    return {"vendor_id": vid, "product_id": pid, "id": f"{vid:04x}:{pid:04x}", "path": path,
            "serial": _text(d.get("serial_number")), "manufacturer": _text(d.get("manufacturer_string")),
            "product": name, "interface": d.get("interface_number", -1),
            "usage_page": d.get("usage_page", 0), "usage": d.get("usage", 0),
            "bus": _BUS.get(bus, "unknown") if isinstance(bus, int) else "unknown",
            "profile": match_profile(vid, pid) or "generic", "access": hidraw_access(path), "supported": True,
            "_raw_path": d.get("path")}


def enumerate_gamepads(mod: Any = None) -> list[dict]:
    """Game controllers hidapi sees: usage page 0x01 with usage 0x04 or 0x05, plus any
    interface of a pad faced has a profile for.  One entry per device path."""
    mod = mod or backend()
    out, seen = [], set()
    for d in mod.enumerate(0, 0):
        page, usage = d.get("usage_page", 0), d.get("usage", 0)
        vid, pid = int(d.get("vendor_id", 0)), int(d.get("product_id", 0))
        is_pad = page == 0x01 and usage in GAMEPAD_USAGES
        if not is_pad and not (match_profile(vid, pid) and page in (0, 0x01)):
            continue
        info = _describe(d)
        if info["path"] in seen:
            continue
        seen.add(info["path"])
        out.append(info)
    return out


def list_gamepads(sys_root: str = "/sys") -> list[dict]:
    """Every game controller for ``faced devices``: the HID ones hidapi enumerates
    (``supported``: True, ``profile``, ``access``) and Xbox pads on USB, which are not HID
    (``supported``: False, with a ``note`` saying what to do).  Raises DeviceError with an
    install hint when hidapi is missing."""
    pads = [{k: v for k, v in p.items() if not k.startswith("_")} for p in enumerate_gamepads()]
    return pads + xbox_usb_devices(sys_root)


def parse_selector(selector: str) -> tuple[str, Any]:
    """``auto`` | ``none`` | ``VID:PID`` (hex) | ``path:/dev/hidrawN`` | ``serial:TEXT``."""
    s = selector.strip()
    if s in ("auto", "none"):
        return (s, None)
    if s.startswith("path:"):
        return ("path", s[5:])
    if s.startswith("serial:"):
        return ("serial", s[7:])
    parts = s.split(":")
    if len(parts) == 2:
        try:
            return ("id", (int(parts[0], 16), int(parts[1], 16)))
        except ValueError:
            pass
    raise ValueError(f"gamepad selector {selector!r}: use 'auto', 'none', 'VID:PID' in hex (054c:09cc), "
                     f"'path:/dev/hidrawN' or 'serial:TEXT'")


def select_device(pads: list[dict], selector: str) -> dict | None:
    """The first of ``pads`` that ``selector`` picks, or None."""
    how, arg = parse_selector(selector)
    for p in pads:
        if how == "auto" or (how == "path" and p["path"] == arg) or (how == "serial" and p["serial"] == arg) \
                or (how == "id" and (p["vendor_id"], p["product_id"]) == arg):
            return p
    return None


class HidGamepadReader:
    """Finds, opens and reads one gamepad on its own thread; re-finds it after unplugging.

    ``on_report(report, decoder)`` gets every input report; ``on_attach(info)`` and
    ``on_detach(reason)`` the connection changes; ``on_waiting(message)`` why no pad is
    open (no pad, permission, unknown descriptor) - called on every poll, so the callee
    logs only changes.
    """

    def __init__(self, selector: str, on_report: Callable[[bytes, Decoder], None],
                 on_attach: Callable[[dict], None], on_detach: Callable[[str], None],
                 on_waiting: Callable[[str], None], poll_s: float = 1.0, read_timeout_ms: int = 100,
                 sys_root: str = "/sys", mod: Any = None) -> None:
        parse_selector(selector)
        self.selector = selector
        self.on_report, self.on_attach, self.on_detach, self.on_waiting = on_report, on_attach, on_detach, on_waiting
        self.poll_s = poll_s
        self.read_timeout_ms = read_timeout_ms
        self.sys_root = sys_root
        self._mod = mod
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.device: dict | None = None

    def start(self) -> None:
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="faced-hid", daemon=True)
        self._thread.start()

    def stop(self, timeout: float = 2.0) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout)
            self._thread = None

    # ---- the thread --------------------------------------------------------------------
    def _run(self) -> None:
        try:
            mod = self._mod or backend()
        except DeviceError as err:
            self.on_waiting(str(err))
            return
        while not self._stop.is_set():
            try:
                dev, decoder, info = self._find_and_open(mod)
            except DeviceError as err:
                self.on_waiting(str(err))
                self._stop.wait(self.poll_s)
                continue
            except Exception as err:  # noqa: BLE001 - hidapi/udev trouble: report it and keep polling
                self.on_waiting(f"looking for a gamepad failed: {type(err).__name__}: {err}")
                self._stop.wait(self.poll_s)
                continue
            self.device = info
            self.on_attach({k: v for k, v in info.items() if not k.startswith("_")})
            reason = self._read_loop(dev, decoder, info)
            try:
                dev.close()
            except Exception:  # noqa: BLE001 - the device is gone already
                pass
            self.device = None
            if reason is not None:
                self.on_detach(reason)

    def _find_and_open(self, mod: Any) -> tuple[Any, Decoder, dict]:
        pads = enumerate_gamepads(mod)
        info = select_device(pads, self.selector)
        if info is None:
            if pads:
                seen = ", ".join(f"{p['product']} ({p['id']}, {p['path']})" for p in pads)
                raise DeviceError(f"no gamepad matches {self.selector!r}; found: {seen}")
            xbox = xbox_usb_devices(self.sys_root)
            if xbox:
                raise DeviceError(xbox_usb_message(xbox[0]["product"]))
            raise DeviceError(f"no gamepad found (HID usage page 0x01, usage 0x04/0x05); "
                              f"polling every {self.poll_s:g} s for one to be plugged in")
        name = f"{info['product']} ({info['id']}, {info['path']})"
        if info["access"] == "denied":
            raise DeviceError(permission_message(info["path"], name))
        dev = mod.device()
        try:
            dev.open_path(info["_raw_path"])
        except OSError as err:
            if hidraw_access(info["path"]) == "denied":
                raise DeviceError(permission_message(info["path"], name)) from err
            raise DeviceError(f"could not open {name}: {err}") from err
        try:
            descriptor = None
            if info["profile"] == "generic":
                try:
                    descriptor = bytes(dev.get_report_descriptor())
                except (OSError, AttributeError) as err:
                    raise DeviceError(f"{name}: could not read its report descriptor ({err}); "
                                      f"hidapi 0.14 or newer is needed") from err
            decoder = make_decoder(info["profile"], descriptor, name, info["product_id"])
            self._init_device(dev, info, decoder)
        except Exception:
            dev.close()
            raise
        return dev, decoder, info

    def _init_device(self, dev: Any, info: dict, decoder: Decoder) -> None:
        """What a pad needs before it sends full reports."""
        profile, bt = info["profile"], info["bus"] == "bluetooth"
        try:
            if profile == "dualshock4" and bt:
                dev.get_feature_report(0x02, 37)   # switches Bluetooth to the full 0x11 reports
            elif profile == "dualsense" and bt:
                dev.get_feature_report(0x05, 41)   # switches Bluetooth to the full 0x31 reports
            elif profile == "switch-pro":
                if info["bus"] == "unknown":
                    dev.write(switch_init_reports(False)[0])
                    bt = self._await(dev, 0x81, 0.1) is None
                for report in switch_init_reports(bt):
                    dev.write(report)
                    reply = self._await(dev, 0x81 if report[0] == 0x80 else 0x21, 0.1)
                    if reply is not None and hasattr(decoder, "take_reply"):
                        decoder.take_reply(reply)
        except (OSError, ValueError) as err:
            log.warning("gamepad %s: init step failed (%s); reading what it sends", info["product"], err)

    def _await(self, dev: Any, report_id: int, timeout_s: float) -> bytes | None:
        """The first report with ``report_id`` within ``timeout_s``, or None."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            data = dev.read(64, 10)
            if data and data[0] == report_id:
                return bytes(data)
        return None

    def _read_loop(self, dev: Any, decoder: Decoder, info: dict) -> str | None:
        while not self._stop.is_set():
            try:
                data = dev.read(1024, self.read_timeout_ms)   # DS4 Bluetooth reports reach 547 bytes
            except (OSError, ValueError) as err:
                return f"{info['product']} ({info['path']}) unplugged or unreadable: {err}"
            if data:
                try:
                    self.on_report(bytes(data), decoder)
                except Exception:  # a consumer bug must not end the read thread
                    log.exception("gamepad %s: report handler failed", info["product"])
        return None
