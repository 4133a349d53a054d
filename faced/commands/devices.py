"""``faced devices``: the cameras, gamepads and audio inputs faced can see.

Each kind is listed by its own adapter (``faced.devices.camera.list_cameras``,
``faced.devices.hid.list_gamepads``, ``faced.devices.audio.list_audio_devices``),
imported only here and only when the command runs.  A kind whose adapter or library is
missing is reported in the output (``"error"``) instead of failing the command.
"""

from __future__ import annotations

import argparse
import importlib
import json
from typing import Any

KINDS: dict[str, tuple[str, str]] = {
    # kind: (module, function)
    "cameras": ("faced.devices.camera", "list_cameras"),
    "gamepads": ("faced.devices.hid", "list_gamepads"),
    "audio": ("faced.devices.audio", "list_audio_devices"),
}


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("devices", help="list the cameras, gamepads and audio inputs faced can see",
                       description="List the cameras (V4L2), gamepads (HID) and audio input devices "
                                   "(PortAudio, including PulseAudio/PipeWire) that faced can open. "
                                   "A camera's index or path goes in [sources.webcam] device, an audio input's "
                                   "name or index in [sources.lipsync] device, a gamepad's VID:PID in "
                                   "[sources.rig] gamepad.")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.add_argument("--kind", choices=sorted(KINDS), action="append",
                   help="only this kind (repeatable; default: all)")
    p.set_defaults(func=run)


def collect(kinds: list[str] | None = None) -> dict[str, dict[str, Any]]:
    """``{kind: {"devices": [...]}}`` or ``{kind: {"devices": [], "error": why}}``."""
    out: dict[str, dict[str, Any]] = {}
    for kind in kinds or list(KINDS):
        module, func = KINDS[kind]
        try:
            fn = getattr(importlib.import_module(module), func)
        except (ImportError, AttributeError) as err:
            out[kind] = {"devices": [], "error": f"not available in this installation ({module}.{func}: {err})"}
            continue
        try:
            out[kind] = {"devices": [_plain(d) for d in fn()]}
        except Exception as err:  # noqa: BLE001 - one kind failing must not hide the others
            out[kind] = {"devices": [], "error": f"{type(err).__name__}: {err}"}
    return out


def _plain(d: Any) -> Any:
    if isinstance(d, dict):
        return {str(k): _plain(v) for k, v in d.items()}
    if isinstance(d, (list, tuple)):
        return [_plain(v) for v in d]
    if isinstance(d, (str, int, float, bool)) or d is None:
        return d
    return str(d)


def _describe(kind: str, d: dict) -> str:
    if kind == "audio":
        mark = " (default)" if d.get("default") else ""
        if d.get("pulse_source"):
            mark += f'  -> device = "{d.get("device")}", pulse_source = "{d["pulse_source"]}"'
        index = "-" if d.get("index") is None else d.get("index")
        return (f"{index:>3}  {d.get('name')!s}  [{d.get('hostapi')}, {d.get('channels')} ch, "
                f"{d.get('default_rate', 0):g} Hz]{mark}")
    if kind == "cameras":
        name = d.get("name") or d.get("card") or ""
        cap = "" if d.get("capture", True) else " (no capture)"
        return f"{d.get('path', '?')}  {name}{cap}"
    parts = [str(d[k]) for k in ("path", "product", "name") if d.get(k) not in (None, "")]
    vid, pid = d.get("vendor_id"), d.get("product_id")
    if isinstance(vid, int) and isinstance(pid, int):
        parts.append(f"{vid:04x}:{pid:04x}")
    for k in ("profile", "access", "note"):
        if d.get(k) not in (None, ""):
            parts.append(f"{k}: {d[k]}")
    return "  ".join(parts) or json.dumps(d)


def format_table(result: dict[str, dict[str, Any]]) -> str:
    lines = []
    for kind, info in result.items():
        devices = info.get("devices", [])
        lines.append(f"{kind}:")
        if info.get("error"):
            lines.append(f"  (cannot list: {info['error']})")
        elif not devices:
            lines.append("  (none found)")
        for d in devices:
            lines.append("  " + (_describe(kind, d) if isinstance(d, dict) else str(d)))
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    result = collect(args.kind)
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print(format_table(result))
    return 0


__all__ = ["KINDS", "register", "collect", "format_table", "run"]
