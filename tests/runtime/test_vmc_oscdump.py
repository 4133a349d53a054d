"""The VMC stream decoded by liblo's oscdump, a receiver faced did not write."""

import re

from faced.testing import DaemonProcess

BUNDLE = re.compile(r"^([0-9a-f]{8}\.[0-9a-f]{8}) (\S+) ?(\S*)(.*)$")


def bundles(lines):
    """Group oscdump lines (``<timetag> <address> <types> <args>``) into bundles by timetag
    boundaries: every bundle starts with /VMC/Ext/OK."""
    out, cur = [], None
    for line in lines:
        m = BUNDLE.match(line.strip())
        if not m:
            continue
        _, addr, types, args = m.groups()
        if addr == "/VMC/Ext/OK":
            cur = []
            out.append(cur)
        if cur is not None:
            cur.append((addr, types, [a.strip('"') for a in args.split()]))
    return out[:-1]  # the last one may be cut short


def test_oscdump_sees_one_complete_bundle_per_frame(oscdump):
    d1, d2 = oscdump(), oscdump()
    with DaemonProcess(vmc_ports=[d1.port, d2.port], disable=("idle",),
                       extra="[sources.constant]\nfade_ms = 0\n"
                             "weights = { jawOpen = 0.625, mouthSmile_L = 0.25, headYaw = 12.0 }\n") as d:
        for dump in (d1, d2):
            lines = dump.wait_lines(lambda ls: len(bundles(ls)) >= 5)
            bs = bundles(lines)
            assert len(bs) >= 5, lines[:20]
            for b in bs:
                addrs = [a for a, _, _ in b]
                assert addrs.count("/VMC/Ext/T") == 1
                vals = [(args[0], float(args[1]), types) for a, types, args in b if a == "/VMC/Ext/Blend/Val"]
                assert len(vals) == 52
                assert all(t == "sf" for _, _, t in vals)  # float32 only
                last_val = max(i for i, a in enumerate(addrs) if a == "/VMC/Ext/Blend/Val")
                assert addrs.index("/VMC/Ext/Blend/Apply") == last_val + 1
                w = {n: v for n, v, _ in vals}
                assert w["jawOpen"] == 0.625 and w["mouthSmileLeft"] == 0.25 and w["eyeBlinkLeft"] == 0.0
                head = [args for a, types, args in b if a == "/VMC/Ext/Bone/Pos" and args[0] == "Head"]
                assert len(head) == 1 and len(head[0]) == 8
                qx, qy, qz, qw = map(float, head[0][4:8])
                # yaw 12 deg about +Y (glTF) is (0, -sin 6deg, 0, cos 6deg) in Unity's frame
                assert abs(qy + 0.104528) < 1e-4 and abs(qw - 0.994522) < 1e-4 and abs(qx) < 1e-6
        assert d.stop() == 0


def test_vrm_profile_names_reach_the_receiver(oscdump):
    dump = oscdump()
    with DaemonProcess(vmc_ports=[dump.port], disable=("idle",),
                       extra="[sinks.vmc]\nprofile = \"vrm\"\n[sources.constant]\nfade_ms = 0\n"
                             "weights = { jawOpen = 0.5, eyeBlinkLeft = 1.0 }\n"):
        bs = bundles(dump.wait_lines(lambda ls: len(bundles(ls)) >= 2))
        assert bs
        vals = {args[0]: float(args[1]) for a, _, args in bs[0] if a == "/VMC/Ext/Blend/Val"}
        assert vals["A"] == 0.5 and vals["Blink_L"] == 1.0 and vals["Blink_R"] == 0.0
        assert "jawOpen" not in vals


def _bones(bundle):
    return {args[0]: [float(x) for x in args[1:]] for a, types, args in bundle
            if a == "/VMC/Ext/Bone/Pos" and types == "sfffffff"}


def test_rest_positions_and_eyes_in_every_bundle(oscdump):
    """Head and both eyes at the template humanoid's local positions in every bundle,
    also while no source drives gaze (then at rest rotation)."""
    dump = oscdump()
    with DaemonProcess(vmc_ports=[dump.port], disable=("idle",),
                       extra="[sources.constant]\nfade_ms = 0\nweights = { jawOpen = 0.5 }\n"):
        bs = bundles(dump.wait_lines(lambda ls: len(bundles(ls)) >= 5))
    assert len(bs) >= 5
    for b in bs:
        bones = _bones(b)
        assert list(bones) == ["Head", "LeftEye", "RightEye"]
        assert bones["Head"][0] == 0.0 and bones["Head"][2] == 0.0 and abs(bones["Head"][1] - 0.1417) < 1e-6
        assert abs(bones["LeftEye"][0] + 0.0283) < 1e-6 and abs(bones["RightEye"][0] - 0.0283) < 1e-6
        assert all(abs(bones[e][1] - 0.0354) < 1e-6 for e in ("LeftEye", "RightEye"))
        assert bones["LeftEye"][3:] == [0.0, 0.0, 0.0, 1.0] and bones["RightEye"][3:] == [0.0, 0.0, 0.0, 1.0]


def test_godot_preset_sends_a_whole_body_from_the_avatar(oscdump, tmp_path):
    """preset = "godot": PascalCase names and every humanoid bone, the avatar's own rest
    positions where it has them (a VRM 1.0 file made here), the template elsewhere."""
    from faced.character.glb import write_glb
    from faced.wire.vmc import BODY_BONES

    nodes = [{"name": "Hips", "translation": [0.0, 1.0, 0.0], "children": [1]},
             {"name": "Head", "translation": [0.0, 0.125, 0.015625], "children": [2, 3]},
             {"name": "EyeL", "translation": [0.03125, 0.0625, 0.03125]},
             {"name": "EyeR", "translation": [-0.03125, 0.0625, 0.03125]}]
    doc = {"asset": {"version": "2.0"}, "nodes": nodes, "extensions": {"VRMC_vrm": {"humanoid": {"humanBones": {
        "hips": {"node": 0}, "head": {"node": 1}, "leftEye": {"node": 2}, "rightEye": {"node": 3}}}}}}
    avatar = tmp_path / "me.vrm"
    avatar.write_bytes(write_glb(doc, b""))
    dump = oscdump()
    extra = (f'[sinks.vmc]\npreset = "godot"\navatar = "{avatar}"\n'
             "[sources.constant]\nfade_ms = 0\nweights = { jawOpen = 0.75 }\n")
    with DaemonProcess(vmc_ports=[dump.port], disable=("idle",), extra=extra):
        bs = bundles(dump.wait_lines(lambda ls: len(bundles(ls)) >= 2))
    b = bs[0]
    vals = {args[0]: float(args[1]) for a, _, args in b if a == "/VMC/Ext/Blend/Val"}
    assert vals["JawOpen"] == 0.75 and "MouthLeft" in vals and "jawOpen" not in vals
    bones = _bones(b)
    assert list(bones) == ["Head", "LeftEye", "RightEye", *BODY_BONES]
    assert bones["Head"][:3] == [-0.0, 0.125, 0.015625]          # VRM 1.0: x negated
    assert bones["LeftEye"][:3] == [-0.03125, 0.0625, 0.03125]
    assert bones["Hips"][:3] == [-0.0, 1.0, 0.0]
    assert abs(bones["Spine"][1] - 0.1594) < 1e-6                   # not in the avatar: template
