"""Arrows one way: device adapters import only downwards (core, wire, devices, errors, native,
schema), and the offline retargeting core imports no device code."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import faced

PKG = Path(faced.__file__).parent
ALLOWED_FROM_DEVICES = ("faced.core", "faced.wire", "faced.devices", "faced.errors", "faced.schema",
                        "faced.channels", "faced.jsonlines", "faced.native")


def faced_imports(path: Path) -> set[str]:
    """Every faced module a file imports (at module level or inside functions)."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            if node.module == "faced":          # from faced import x: the module faced.x
                out.update(f"faced.{a.name}" for a in node.names)
            else:
                out.add(node.module)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
    return {m for m in out if m == "faced" or m.startswith("faced.")}


def test_devices_import_only_downwards() -> None:
    bad = {}
    files = sorted((PKG / "devices").rglob("*.py"))
    assert len(files) > 15
    for path in files:
        wrong = {m for m in faced_imports(path) if not m.startswith(ALLOWED_FROM_DEVICES)}
        if wrong:
            bad[str(path.relative_to(PKG))] = sorted(wrong)
    assert not bad, bad


def test_the_native_builder_is_a_leaf() -> None:
    # faced.native (the C libraries' builder, shared by the fit and the retarget kernel) is
    # allowed below devices and retarget only because it imports no faced module at all
    assert faced_imports(PKG / "native.py") == set()


def test_trackers_take_landmarks_from_core() -> None:
    for path in (PKG / "devices" / "trackers").glob("*.py"):
        assert "faced.retarget.types" not in faced_imports(path), path
    from faced.core.landmarks import Landmarks
    from faced.retarget.types import Landmarks as Reexported
    assert Reexported is Landmarks


def test_offline_retargeting_imports_no_device_code() -> None:
    assert not any(m.startswith("faced.devices") for m in faced_imports(PKG / "retarget" / "offline.py"))
    code = ("import sys, faced.retarget.offline, faced.core.landmarks\n"
            "print(sorted(m for m in sys.modules if m.startswith('faced.devices')))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[]"
