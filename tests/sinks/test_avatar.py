"""Rest poses read from avatar files made with faced's own glb writer: VRM 1.0, VRM 0.x,
named glTF nodes (faced's reference head), and bad files that fall back to the template."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from faced.character import build_head
from faced.character.glb import read_glb, write_glb
from faced.character.avatar import AvatarError, load_avatar
from faced.sinks.vmc import VmcOptions, VmcSink
from faced.wire.vmc import DEFAULT_REST

HALF = math.sqrt(0.5)


def humanoid_nodes() -> list[dict]:
    return [
        {"name": "Root", "children": [1]},
        {"name": "J_Bip_C_Hips", "translation": [0.0, 0.9, 0.0], "children": [2]},
        {"name": "J_Bip_C_Neck", "translation": [0.0, 0.5, -0.01], "children": [3]},
        {"name": "J_Bip_C_Head", "translation": [0.0, 0.12, 0.005], "children": [4, 5]},
        {"name": "J_Adj_L_FaceEye", "translation": [0.03, 0.06, 0.025], "rotation": [0.0, HALF, 0.0, HALF]},
        {"name": "J_Adj_R_FaceEye", "translation": [-0.03, 0.06, 0.025]},
    ]


def write(path, doc: dict) -> str:
    doc = {"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}], **doc}
    path.write_bytes(write_glb(doc, b""))
    return str(path)


def test_vrm1_humanbones_become_unity_local_positions(tmp_path):
    f = write(tmp_path / "a.vrm", {"nodes": humanoid_nodes(), "extensionsUsed": ["VRMC_vrm"], "extensions": {
        "VRMC_vrm": {"specVersion": "1.0", "humanoid": {"humanBones": {
            "hips": {"node": 1}, "neck": {"node": 2}, "head": {"node": 3}, "leftEye": {"node": 4},
            "rightEye": {"node": 5}}}}}})
    pose = load_avatar(f)
    # VRM 1.0 faces +Z: glTF -> Unity negates x (and the quaternion's y and z)
    assert pose.bones["Head"].position == (-0.0, 0.12, 0.005)
    assert pose.bones["LeftEye"].position == (-0.03, 0.06, 0.025)
    assert pose.bones["RightEye"].position == (0.03, 0.06, 0.025)
    assert pose.bones["LeftEye"].rotation == pytest.approx((0.0, -HALF, -0.0, HALF))
    assert pose.bones["Hips"].position == (-0.0, 0.9, 0.0)
    assert "VRM 1.0" in pose.source and f in pose.source


def test_vrm0_humanbones_mirror_z(tmp_path):
    nodes = humanoid_nodes()
    for n in nodes[4:]:   # a VRM 0.x model faces -Z: its left eye is at -x, in front at -z
        n["translation"] = [-n["translation"][0], n["translation"][1], -n["translation"][2]]
    nodes[3]["translation"] = [0.0, 0.12, -0.005]
    f = write(tmp_path / "b.vrm", {"nodes": nodes, "extensions": {"VRM": {"humanoid": {"humanBones": [
        {"bone": "head", "node": 3}, {"bone": "leftEye", "node": 4}, {"bone": "rightEye", "node": 5}]}}}})
    pose = load_avatar(f)
    # the same avatar as the VRM 1.0 one, so the same Unity positions
    assert pose.bones["Head"].position == (0.0, 0.12, 0.005)
    assert pose.bones["LeftEye"].position == (-0.03, 0.06, 0.025)
    assert pose.bones["RightEye"].position == (0.03, 0.06, 0.025)


def test_named_nodes_of_faceds_reference_head(tmp_path):
    path = tmp_path / "head.glb"
    path.write_bytes(build_head())
    doc, _ = read_glb(path.read_bytes())
    by_name = {n.get("name"): n for n in doc["nodes"]}
    pose = load_avatar(path)
    for bone, node in (("Head", "Head"), ("LeftEye", "EyeLeft"), ("RightEye", "EyeRight")):
        t = by_name[node].get("translation", [0.0, 0.0, 0.0])
        assert pose.bones[bone].position == pytest.approx((-t[0], t[1], t[2]))
    # the character's left eye is on its left: -x in Unity
    assert pose.bones["LeftEye"].position[0] < 0 < pose.bones["RightEye"].position[0]


def test_node_matrix_gives_translation_and_rotation(tmp_path):
    a = 0.6
    c, s = math.cos(a), math.sin(a)
    m = [c, 0, -s, 0, 0, 1, 0, 0, s, 0, c, 0, 0.1, 0.2, 0.3, 1]   # column-major: rotation a about +Y
    f = write(tmp_path / "m.glb", {"nodes": [{"name": "Head", "matrix": m}]})
    pose = load_avatar(f)
    assert pose.bones["Head"].position == pytest.approx((-0.1, 0.2, 0.3))
    want = (0.0, -math.sin(a / 2), 0.0, math.cos(a / 2))   # glTF (0, sin, 0, cos) mirrored
    assert pose.bones["Head"].rotation == pytest.approx(want, abs=1e-9)


@pytest.mark.parametrize("content,why", [
    (b"hello, not a model", "not a glTF/VRM file"),
    (json.dumps({"asset": {"version": "2.0"}, "nodes": [{"name": "Body"}]}).encode(), "no node named Head"),
    (write_glb({"nodes": [{"name": "x"}], "extensions": {"VRMC_vrm": {"humanoid": {"humanBones": {
        "hips": {"node": 0}}}}}}, b""), "has no head bone"),
    (write_glb({"nodes": [{"name": "x"}], "extensions": {"VRM": {}}}, b""), "without extensions.VRM.humanoid"),
    (write_glb({"nodes": [{"name": "Head", "translation": [0, "a", 0]}]}, b""), "3 finite numbers"),
])
def test_bad_avatars_say_what_is_missing(tmp_path, content, why):
    path = tmp_path / "bad.glb"
    path.write_bytes(content)
    with pytest.raises(AvatarError, match=why) as err:
        load_avatar(path)
    assert str(path) in str(err.value)


def test_the_sink_uses_the_template_when_the_avatar_is_bad(tmp_path):
    path = tmp_path / "broken.vrm"
    path.write_bytes(b"\x00" * 64)
    sink = VmcSink("vmc", VmcOptions(targets=["127.0.0.1:9"], avatar=str(path)))
    sink.open()
    try:
        h = sink.health()
        assert h["counters"]["avatar_errors"] == 1
        assert str(path) in h["last_error"] and "template" in h["last_error"]
        assert sink.rest.bones["Head"] == DEFAULT_REST.bones["Head"]
    finally:
        sink.close()


def test_missing_avatar_file_is_an_error_naming_it(tmp_path):
    with pytest.raises(AvatarError, match="cannot read"):
        load_avatar(tmp_path / "nope.vrm")
    assert np.isfinite(DEFAULT_REST.bones["Head"].position).all()
