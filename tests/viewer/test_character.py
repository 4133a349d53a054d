"""The reference head: valid glTF, 52 named targets that each move the right part."""

from __future__ import annotations

import numpy as np
import pytest

from faced.channels import ARKIT_NAMES
from faced.character import build_head
from faced.character import parts as pt
from faced.character import skin as sk
from faced.character.build import face_geometry
from faced.character.glb import read_accessor, read_glb
from viewer_testlib import validate


@pytest.fixture(scope="module")
def head_bytes() -> bytes:
    return build_head()


@pytest.fixture(scope="module")
def geometry():
    return face_geometry()


def test_head_passes_the_khronos_validator(head_bytes, tmp_path):
    path = tmp_path / "head.glb"
    path.write_bytes(head_bytes)
    report = validate(path)
    assert report["errors"] == 0, report["messages"]
    assert report["warnings"] == 0, report["messages"]
    assert report["info"]["hasMorphTargets"] is True
    assert report["info"]["materialCount"] >= 6


def test_head_structure(head_bytes):
    doc, blob = read_glb(head_bytes)
    names = {n["name"] for n in doc["nodes"]}
    assert {"Head", "Face", "EyeLeft", "EyeRight", "Neck"} <= names
    face = next(m for m in doc["meshes"] if m["name"] == "Face")
    assert face["extras"]["targetNames"] == list(ARKIT_NAMES)
    for prim in face["primitives"]:
        assert len(prim["targets"]) == 52
    mats = {doc["materials"][p["material"]]["name"] for p in face["primitives"]}
    assert {"skin", "brow", "teeth", "tongue", "mouth"} <= mats
    eye = next(m for m in doc["meshes"] if m["name"] == "Eye")
    assert {doc["materials"][p["material"]]["name"] for p in eye["primitives"]} == {"sclera", "iris", "pupil"}
    # the eyes sit on either side: EyeLeft at +X (the character's left)
    head = next(n for n in doc["nodes"] if n["name"] == "Head")
    eyes = {doc["nodes"][i]["name"]: doc["nodes"][i]["translation"] for i in head["children"]
            if doc["nodes"][i]["name"].startswith("Eye")}
    assert eyes["EyeLeft"][0] > 0.02 and eyes["EyeRight"][0] < -0.02


def test_generation_is_deterministic(head_bytes):
    assert build_head() == head_bytes


def test_sparse_targets_decode_to_the_generated_deltas(head_bytes, geometry):
    pos, _c, tris, _a, _r, deltas = geometry
    doc, blob = read_glb(head_bytes)
    face = next(m for m in doc["meshes"] if m["name"] == "Face")
    for prim in face["primitives"]:
        used = np.unique(tris[doc["materials"][prim["material"]]["name"]])   # its own vertices
        base = read_accessor(doc, blob, prim["attributes"]["POSITION"])
        np.testing.assert_allclose(base, pos[used], atol=1e-6)
        for k in (ARKIT_NAMES.index("jawOpen"), ARKIT_NAMES.index("browInnerUp")):
            d = read_accessor(doc, blob, prim["targets"][k]["POSITION"])
            np.testing.assert_allclose(d, deltas[ARKIT_NAMES[k]][used], atol=2e-6)


def _moved(delta: np.ndarray, mm: float = 1.0) -> np.ndarray:
    return np.linalg.norm(delta, axis=1) > mm / 1000


# (where the biggest movement must be): a predicate on the moved vertices' rest positions
MOUTH_Y = float(pt.mouth_front()[1])
EYE_Y = float(pt.eye_centre(1.0)[1])


def _region_of(name: str):
    if name.startswith("brow"):
        return lambda p: p[:, 1] > EYE_Y + 0.01
    if name.startswith("eye"):
        return lambda p: np.abs(p[:, 1] - EYE_Y) < 0.03
    if name.startswith("cheek"):
        return lambda p: (p[:, 1] < EYE_Y) & (p[:, 1] > MOUTH_Y - 0.03)
    if name.startswith("nose"):
        return lambda p: (p[:, 1] < EYE_Y) & (p[:, 1] > MOUTH_Y - 0.01) & (np.abs(p[:, 0]) < 0.03)
    # mouth, jaw, tongue
    return lambda p: (p[:, 1] < MOUTH_Y + 0.025) & (p[:, 1] > MOUTH_Y - 0.06)


@pytest.mark.parametrize("name", ARKIT_NAMES)
def test_every_target_moves_the_right_part_visibly(name, geometry):
    pos, _c, _t, _a, ranges, deltas = geometry
    d = deltas[name]
    size = np.linalg.norm(d, axis=1)
    # eyes turn as nodes; their lids follow gaze only a little sideways
    least = 0.002 if name.startswith(("eyeLookIn", "eyeLookOut")) else 0.003
    assert size.max() > least, f"{name} moves at most {size.max() * 1000:.2f} mm"
    big = size > 0.5 * size.max()
    inside = _region_of(name)(pos[big])
    assert inside.mean() > 0.9, f"{name}: only {inside.mean():.0%} of its big movement is in its region"
    # the side in the name is the character's own: Left = +X
    if name.endswith("Left") or name.endswith("Right"):
        sign = 1.0 if name.endswith("Left") else -1.0
        x = pos[big, 0]
        if name.startswith("eyeLook"):
            lids = ranges["lidsL" if sign > 0 else "lidsR"]
            assert big[lids].any() and not big[ranges["lidsR" if sign > 0 else "lidsL"]].any()
        elif name not in ("mouthLeft", "mouthRight", "jawLeft", "jawRight"):
            assert (sign * x > 0).mean() > 0.9, f"{name} moves the wrong side"
        else:
            # whole-mouth / jaw shifts move toward the named side
            assert np.sign(d[big, 0]).mean() * sign > 0.9


def test_directions_are_plausible(geometry):
    pos, _c, _t, attrs, ranges, deltas = geometry
    lower_lip = (attrs["side"] < 0) & (attrs["flap"] == 0)
    assert deltas["jawOpen"][lower_lip, 1].mean() < -0.01          # lower lip goes down > 1 cm
    upper_lip = (attrs["side"] > 0) & (attrs["flap"] == 0)
    assert np.abs(deltas["jawOpen"][upper_lip]).max() < 1e-9        # upper lip stays
    brow_l = ranges["browL"]
    assert deltas["browInnerUp"][brow_l, 1].max() > 0.003
    assert deltas["browDownLeft"][brow_l, 1].min() < -0.003
    assert np.abs(deltas["browDownLeft"][ranges["browR"]]).max() < 2e-4   # the other brow stays
    tongue = ranges["tongue"]
    assert deltas["tongueOut"][tongue, 2].max() > 0.02               # tongue comes out 2 cm
    corner = (np.abs(attrs["theta"] - sk.THETA_CORNER) < 1) & (np.abs(attrs["phi"] - sk.PHI_MOUTH) < 1)
    assert deltas["mouthSmileLeft"][corner, 1].mean() > 0.004        # left corner goes up
    assert deltas["mouthFrownLeft"][corner, 1].mean() < -0.004
    lids = ranges["lidsL"]
    assert deltas["eyeBlinkLeft"][lids, 1].min() < -0.006            # upper lid comes down
    assert deltas["eyeWideLeft"][lids, 1].max() > 0.001


def _skin_gap(points: np.ndarray) -> np.ndarray:
    """Signed distance-like gap of points to the skin along their direction (m, > 0 outside)."""
    r = np.linalg.norm(points, axis=1)
    th = np.degrees(np.arctan2(points[:, 0], points[:, 2]))
    ph = np.degrees(np.arcsin(points[:, 1] / r))
    t, p = th.copy(), ph.copy()
    for _ in range(8):
        s, _n = sk.surface(t, p)
        rs = np.linalg.norm(s, axis=1)
        t += th - np.degrees(np.arctan2(s[:, 0], s[:, 2]))
        p += ph - np.degrees(np.arcsin(s[:, 1] / rs))
    s, _n = sk.surface(t, p)
    return r - np.linalg.norm(s, axis=1)


def test_mouth_insides_are_hidden_at_rest(geometry):
    pos, _c, _t, _a, ranges, _d = geometry
    for part in ("teethUpper", "teethLower", "tongue", "mouth"):
        gap = _skin_gap(pos[ranges[part]])
        assert gap.max() < 0, f"{part} pokes {gap.max() * 1000:.2f} mm out of the skin"


def test_character_command_writes_a_valid_head(tmp_path):
    import subprocess
    import sys
    out = tmp_path / "head.glb"
    proc = subprocess.run([sys.executable, "-m", "faced", "character", "--out", str(out)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "52 morph targets" in proc.stdout
    assert out.read_bytes() == build_head()
    proc = subprocess.run([sys.executable, "-m", "faced", "character", "--out", str(tmp_path / "no" / "h.glb")],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "--out" in proc.stderr
