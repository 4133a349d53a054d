"""An exported take plays in Blender: Blender's own glTF importer (Debian blender, run
headless) turns it into 52 shape-key curves and head/eye rotation curves whose keys are
the take's frames."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from faced.channels import ARKIT_NAMES
from faced.character import build_head
from faced.export import export_animation, read_take
from viewer_testlib import make_take_lines

BLENDER = shutil.which("blender")
pytestmark = pytest.mark.requires("blender")   # fails when missing (tests/conftest.py)


def test_blender_imports_the_take(tmp_path):
    take, _ = read_take(make_take_lines(120, gaze=True))
    data, _report = export_animation(take, build_head())
    glb = tmp_path / "take.glb"
    glb.write_bytes(data)
    out = tmp_path / "blender.json"
    script = Path(__file__).with_name("blender_check.py")
    proc = subprocess.run([BLENDER, "-b", "--factory-startup", "--python", str(script), "--", str(glb), str(out)],
                          capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert "blender_check: ok" in proc.stdout, proc.stdout[-3000:] + proc.stderr[-3000:]
    r = json.loads(out.read_text())
    assert {"Face", "Head", "EyeLeft", "EyeRight", "Neck"} <= set(r["objects"])
    assert r["key_blocks"]["Face"][1:] == list(ARKIT_NAMES)          # after Blender's "Basis"
    fps = r["fps"]
    for k, name in enumerate(ARKIT_NAMES):
        keys = np.array(r["shape_keys"][name])
        np.testing.assert_allclose(keys[:, 0], take.times * fps, atol=1e-3)
        np.testing.assert_allclose(keys[:, 1], take.weights[:, k], atol=1e-5)
    # rotations: Blender converts axes (Y-up to Z-up) but not the angle of each key
    for obj, quats in (("Head", take.head_quat),):
        w = np.array(r["rotations"][obj]["0"])[:, 1]                  # index 0 is w
        np.testing.assert_allclose(np.abs(w), np.abs(quats[:, 3]), atol=1e-5)
    eye_w = np.array(r["rotations"]["EyeLeft"]["0"])[:, 1]
    # gaze yaw 10, pitch -5: q = q_yaw * q_pitch has w = cos(5 deg) cos(2.5 deg)
    assert np.allclose(np.abs(eye_w), np.cos(np.radians(5.0)) * np.cos(np.radians(2.5)), atol=1e-5)
