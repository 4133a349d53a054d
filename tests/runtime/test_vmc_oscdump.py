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
                       extra="[sources.constant]\nfade_ms = 0\nweights = { jawOpen = 0.625, mouthSmile_L = 0.25, headYaw = 12.0 }\n") as d:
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
                assert addrs.index("/VMC/Ext/Blend/Apply") == max(i for i, a in enumerate(addrs) if a == "/VMC/Ext/Blend/Val") + 1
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
                       extra="[sinks.vmc]\nprofile = \"vrm\"\n[sources.constant]\nfade_ms = 0\nweights = { jawOpen = 0.5, eyeBlinkLeft = 1.0 }\n"):
        bs = bundles(dump.wait_lines(lambda ls: len(bundles(ls)) >= 2))
        assert bs
        vals = {args[0]: float(args[1]) for a, _, args in bs[0] if a == "/VMC/Ext/Blend/Val"}
        assert vals["A"] == 0.5 and vals["Blink_L"] == 1.0 and vals["Blink_R"] == 0.0
        assert "jawOpen" not in vals
