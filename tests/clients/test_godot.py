"""The Godot clients.

Godot 4 cannot run here: its addon and demo are parsed, linted and format-checked with
gdtoolkit.  The Godot 3.2 port of the same receiver runs headless under godot3-server:
it decodes golden vectors and python-osc packets, and receives VMC over real UDP from a
python-osc sender and from the live daemon, printing what it applied to a real
MeshInstance and Skeleton.
"""

from __future__ import annotations

import math
import os
import re
import struct
import subprocess
import sys
from pathlib import Path

import pytest

from faced._version import __version__

ROOT = Path(__file__).resolve().parents[2]
GODOT4 = ROOT / "clients" / "godot"
ADDON = GODOT4 / "addons" / "faced"
GODOT3 = ROOT / "clients" / "godot3"
GD4_SCRIPTS = sorted(ADDON.glob("*.gd")) + sorted((GODOT4 / "demo").glob("*.gd"))


def from_bits(b: int) -> float:
    return struct.unpack(">f", struct.pack(">I", b))[0]


# ---- Godot 4: static checks ---------------------------------------------------------------

def gdtool(tool: str) -> Path:
    """A gdtoolkit command installed beside this interpreter (requirements/test-engines.txt)."""
    exe = Path(sys.executable).parent / tool
    if not exe.exists():
        pytest.fail(f"{tool} not found next to {sys.executable}: pip install -r requirements/test-engines.txt")
    return exe


@pytest.mark.parametrize("tool", ["gdparse", "gdlint"])
def test_godot4_scripts_parse_and_lint(tool):
    exe = gdtool(tool)
    res = subprocess.run([str(exe), *map(str, GD4_SCRIPTS)], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stdout + res.stderr


def test_godot4_scripts_are_formatted():
    exe = gdtool("gdformat")
    res = subprocess.run([str(exe), "--check", *map(str, GD4_SCRIPTS)], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stdout + res.stderr


def test_godot4_addon_layout():
    cfg = (ADDON / "plugin.cfg").read_text()
    assert re.search(r'^script="plugin\.gd"$', cfg, re.M)
    assert re.search(rf'^version="{re.escape(__version__)}"$', cfg, re.M), "plugin.cfg version must follow faced"
    plugin = (ADDON / "plugin.gd").read_text()
    assert 'add_custom_type("FacedReceiver", "Node", preload("faced_receiver.gd")' in plugin
    assert "remove_custom_type" in plugin
    project = (GODOT4 / "project.godot").read_text()
    assert '"res://addons/faced/plugin.cfg"' in project
    main = re.search(r'run/main_scene="res://(.+)"', project).group(1)
    scene = (GODOT4 / main).read_text()
    for path in re.findall(r'path="res://([^"]+)"', scene):
        assert (GODOT4 / path).is_file(), f"{main} references missing {path}"
    # Each script documents what it consumes and emits (## doc comments), is typed.
    for script in ADDON.glob("*.gd"):
        text = script.read_text()
        assert "\n##" in text, f"{script.name} has no ## doc comment"
        for m in re.finditer(r"^(?:static )?func (\w+)\((.*)\)(.*):$", text, re.M):
            assert "->" in m.group(3), f"{script.name}: {m.group(1)} has no return type"
            for param in filter(None, (p.strip() for p in m.group(2).split(","))):
                assert ":" in param, f"{script.name}: {m.group(1)} parameter {param!r} is untyped"


def _functions(path: Path) -> set[str]:
    return set(re.findall(r"^(?:static )?func (\w+)\(", path.read_text(), re.M))


@pytest.mark.parametrize("name", ["osc_reader.gd", "vmc_state.gd", "blend_shape_names.gd", "faced_receiver.gd"])
def test_godot3_port_mirrors_the_godot4_addon(name):
    """The Godot 3 scripts the tests run are the same logic as the Godot 4 addon."""
    g4 = _functions(ADDON / name)
    g3 = _functions(GODOT3 / "addons" / "faced" / name)
    assert g4 - g3 == set() and g3 - g4 == set(), (g4 ^ g3)


def test_both_ports_convert_unity_to_godot_the_same_way():
    for path in (ADDON / "vmc_state.gd", GODOT3 / "addons" / "faced" / "vmc_state.gd"):
        text = path.read_text()
        assert re.search(r"Quat(?:ernion)?\(q\[0\], q\[1\], -q\[2\], -q\[3\]\)", text), path
        assert "Vector3(p[0], p[1], -p[2])" in text, path


# ---- Godot 3: runs ---------------------------------------------------------------------------

@pytest.fixture(scope="session")
def godot3(eng) -> list[str]:
    exe = eng.require_tool("godot3-server")
    return [exe]


def godot_env() -> dict:
    return {**os.environ, "LANG": "en_US.UTF-8", "HOME": os.environ.get("HOME", "/tmp")}


def run_decode(godot3, *args: str) -> list[dict]:
    import json

    res = subprocess.run([*godot3, "--script", "tests/decode.gd", "--", *args], cwd=GODOT3,
                         capture_output=True, text=True, timeout=120, env=godot_env())
    assert res.returncode == 0, res.stdout + res.stderr
    return [json.loads(line) for line in res.stdout.splitlines() if line.startswith("{")]


def plain(got: dict) -> dict:
    """Godot's output (float32 as bit patterns) in the C# driver's shape."""
    if "error" in got:
        return got
    out = {"messages": [], "frame": None}
    for m in got["messages"]:
        args = [from_bits(a) if t == "f" else a for t, a in zip(m["tags"], m["args"])]
        out["messages"].append({"address": m["address"], "tags": m["tags"], "args": args})
    f = got["frame"]
    if f is not None:
        out["frame"] = {"t": from_bits(f["t"]), "loaded": f["loaded"],
                        "weights": {k: from_bits(v) for k, v in f["weights"].items()}}
        for key in ("head", "left_eye", "right_eye"):
            out["frame"][key] = None if f[key] is None else [from_bits(v) for v in f[key]]
    return out


def test_godot3_name_keys(godot3, eng):
    (got,) = run_decode(godot3, "--keys", *eng.NAME_KEYS)
    assert got == eng.NAME_KEYS


def test_godot3_decodes_golden_vectors(godot3, eng):
    vectors = eng.golden_osc_vectors()
    assert vectors, "protocol/golden has no OSC vectors"
    results = run_decode(godot3, *(str(p) for p, _ in vectors))
    assert len(results) == len(vectors)
    for (path, desc), got in zip(vectors, results):
        eng.check_golden_osc(path, desc, plain(got))


def test_godot3_decodes_python_osc_packets(godot3, eng, tmp_path):
    nested = tmp_path / "nested.bin"
    nested.write_bytes(eng.nested_types_bundle([
        (7, "i"), (-2.5, "f"), ("héllo", "s"), (b"\x01\x02\x03", "b"), (2**40, "h"), (1.25, "d"),
        (True, "T"), (False, "F"), (None, "N"), ("", "s")]))
    (got,) = run_decode(godot3, str(nested))
    first, types = got["messages"]
    assert first == {"address": "/first", "tags": "", "args": []}
    assert types["tags"] == "ifsbhdTFNs"
    assert types["args"][0] == 7 and from_bits(types["args"][1]) == -2.5
    assert types["args"][2:] == ["héllo", "010203", str(2**40), 1.25, True, False, None, ""]
    assert got["frame"] is None  # no VMC content


def test_godot3_bad_packets_get_clear_errors(godot3, eng, tmp_path):
    files = []
    for name, (data, _) in eng.BAD_PACKETS.items():
        p = tmp_path / f"{name}.bin"
        p.write_bytes(data)
        files.append(str(p))
    results = run_decode(godot3, *files)
    for (name, (_, expected)), got in zip(eng.BAD_PACKETS.items(), results):
        assert "error" in got, f"{name}: decoded {got}"
        assert expected in got["error"], f"{name}: {got['error']}"


def receive(eng, godot3, port: int, frames: int, shapes: list[str], *flags: str):
    return eng.child([*godot3, "--script", "tests/receive.gd", "--", str(port), str(frames), "60",
                      ",".join(shapes), *flags], cwd=GODOT3, env=godot_env())


def test_godot3_receiver_applies_a_python_osc_stream(godot3, eng):
    # Mesh shapes spelled as characters spell them; the sender uses ARKit names.
    shapes = ["jawOpen", "EyeBlink_L", "MOUTHSMILE_RIGHT", "blendShape1.browInnerUp", "unusedShape"]
    sent = {"jawOpen": 0.625, "eyeBlinkLeft": 0.25, "mouthSmileRight": 0.75, "browInnerUp": 1.0,
            "cheekPuff": 0.5}
    head = (0.0, 0.0, 0.0, 0.0, 0.258819, 0.0, 0.9659258)
    port = eng.free_udp_port()
    with receive(eng, godot3, port, 3, shapes) as proc:
        lines = proc.json_lines(60, until=lambda o: "done" in o)
        assert next(lines) == {"listening": port}
        with eng.Sender(port, eng.vmc_bundle(sent, 4.5, head=head), rate_hz=100):
            out = list(lines)
        assert proc.proc.wait(10) == 0, proc.stderr
    frames = [o for o in out if "applied" in o]
    done = out[-1]["done"]
    assert len(frames) == 3 and done["errors"] == 0 and done["rejected"] == 0
    f32 = eng.float32
    for f in frames:
        received = {k: from_bits(v) for k, v in f["received"].items()}
        assert received == {k: f32(v) for k, v in sent.items()}
        applied = {k: from_bits(v) for k, v in f["applied"].items()}
        assert applied == {"jawOpen": f32(0.625), "EyeBlink_L": f32(0.25), "MOUTHSMILE_RIGHT": f32(0.75),
                           "blendShape1.browInnerUp": 1.0, "unusedShape": 0.0}
        assert f["unmatched"] == ["cheekPuff"]
        assert from_bits(f["t"]) == 4.5
        # Unity (0, s, 0, c) -> Godot (0, s, 0, -c) -> +Z-facing model (0, s, 0, -c) ~ (0, -s, 0, c)
        q = [from_bits(v) for v in f["head_pose"]]
        sign = 1 if q[3] > 0 else -1
        assert [sign * x for x in q] == pytest.approx([0.0, -0.258819, 0.0, 0.9659258], abs=1e-5)


def _pose(f: dict) -> list[float]:
    q = [from_bits(v) for v in f["head_pose"]]
    return q if q[3] >= 0 else [-x for x in q]


def test_godot3_receiver_follows_the_live_daemon(godot3, eng):
    """faced's vmc sink -> Godot 3: control-set weights land on the mesh's blend shapes
    exactly, and the head bone turns by faced's own glTF quaternion (a +Z-facing model)."""
    from faced.channels import euler_to_quat
    from faced.testing import DaemonProcess

    shapes = ["jawOpen", "eyeBlink_L", "MouthSmileLeft", "browDown_R", "tongueOut"]
    port = eng.free_udp_port()
    f32 = eng.float32
    extra = ("[sources.constant]\n"
             "weights = { jawOpen = 0.5, eyeBlinkLeft = 0.75, headYaw = 15.0, headPitch = -10.0, headRoll = 5.0 }\n")
    with receive(eng, godot3, port, 100000, shapes) as proc:
        lines = proc.json_lines(60)
        assert next(lines) == {"listening": port}
        with DaemonProcess(extra=extra, disable=("idle",), vmc_ports=[port]) as daemon:
            def wait_for(expected: dict[str, float]) -> dict:
                for f in lines:
                    if "applied" not in f:
                        continue
                    applied = {k: from_bits(v) for k, v in f["applied"].items()}
                    if all(applied[k] == f32(v) for k, v in expected.items()):
                        return f
                raise AssertionError(f"Godot ended before {expected}: {proc.stderr}")

            first = wait_for({"jawOpen": 0.5, "eyeBlink_L": 0.75, "MouthSmileLeft": 0.0})
            reply = daemon.ctl("constant.set", replace=True,
                               weights={"mouthSmileLeft": 0.25, "browDownRight": 1.0, "tongueOut": 0.125})
            assert reply["ok"], reply
            second = wait_for({"jawOpen": 0.0, "eyeBlink_L": 0.0, "MouthSmileLeft": 0.25,
                               "browDown_R": 1.0, "tongueOut": 0.125})
    assert len(first["received"]) == 52 and first["unmatched"]  # the rest of ARKit is not on this mesh
    want = euler_to_quat(15.0, -10.0, 5.0)
    assert _pose(first) == pytest.approx(list(want), abs=1e-5)
    assert _pose(second) == pytest.approx([0.0, 0.0, 0.0, 1.0], abs=1e-5)


def test_godot3_negative_z_models_take_vmcs_plain_conversion(godot3, eng):
    head = (0.0, 0.0, 0.0, 0.1, 0.2, 0.3, math.sqrt(1 - 0.14))
    port = eng.free_udp_port()
    with receive(eng, godot3, port, 1, ["jawOpen"], "neg_z") as proc:
        lines = proc.json_lines(60, until=lambda o: "done" in o)
        next(lines)
        with eng.Sender(port, eng.vmc_bundle({"jawOpen": 0.5}, 1.0, head=head)):
            out = [o for o in lines if "applied" in o]
    q = [from_bits(v) for v in out[0]["head_pose"]]
    want = [head[3], head[4], -head[5], -head[6]]  # (x, y, -z, -w)
    sign = 1 if (q[3] > 0) == (want[3] > 0) else -1
    assert [sign * x for x in q] == pytest.approx(want, abs=1e-5)


def test_godot3_receiver_survives_a_daemon_restart(godot3, eng):
    from faced.testing import DaemonProcess

    port = eng.free_udp_port()
    with receive(eng, godot3, port, 100000, ["jawOpen"]) as proc:
        lines = proc.json_lines(90)
        assert next(lines) == {"listening": port}
        for value in (0.25, 0.75):
            extra = f"[sources.constant]\nweights = {{ jawOpen = {value} }}\n"
            with DaemonProcess(extra=extra, disable=("idle",), vmc_ports=[port]):
                for f in lines:
                    if "applied" in f and from_bits(f["applied"]["jawOpen"]) == eng.float32(value):
                        break
                else:
                    raise AssertionError(proc.stderr)


def test_godot3_bad_datagrams_are_counted_and_the_stream_goes_on(godot3, eng):
    good = eng.vmc_bundle({"jawOpen": 0.5}, 1.0)
    garbage = [b"\x00\x01garbage", good[:-9], b"/VMC/Ext/Blend/Val\x00\x00,sf\x00"]
    port = eng.free_udp_port()
    with receive(eng, godot3, port, 5, ["jawOpen"]) as proc:
        lines = proc.json_lines(60, until=lambda o: "done" in o)
        next(lines)
        with eng.Sender(port, [garbage[0], good, garbage[1], garbage[2]], rate_hz=200):
            out = list(lines)
    frames = [o for o in out if "applied" in o]
    done = out[-1]["done"]
    assert len(frames) == 5 and all(from_bits(f["applied"]["jawOpen"]) == 0.5 for f in frames)
    assert done["errors"] >= 3 and done["last_error"]


GODOT3_ONLY = [r"\bPoolByteArray\b", r"\bPoolStringArray\b", r"\bQuat\(", r"\bQuat\b(?!ernion)", r"\bReference\b",
               r"^export\b", r"\bMeshInstance\b(?!3D)", r"\bSkeleton\b(?!3D)", r"\bTransform\(",
               r"\bemit_signal\(", r"\bsubarray\(", r"\bget_rotation_quat\(\)"]
GODOT4_ONLY = [r"\bPackedByteArray\b", r"\bQuaternion\b", r"\bRefCounted\b", r"^@export", r"\bMeshInstance3D\b",
               r"\bSkeleton3D\b", r"\bTransform3D\b", r"\.emit\(", r"\bclampf\(", r"\bis_bound\(\)"]


@pytest.mark.parametrize("name", ["osc_reader.gd", "vmc_state.gd", "blend_shape_names.gd", "faced_receiver.gd"])
def test_each_port_uses_its_own_godot_api(name):
    g4 = re.sub(r"#.*", "", (ADDON / name).read_text())
    g3 = re.sub(r"#.*", "", (GODOT3 / "addons" / "faced" / name).read_text())
    for pattern in GODOT3_ONLY:
        assert not re.search(pattern, g4, re.M), f"Godot 4 {name} uses Godot 3 API {pattern}"
    for pattern in GODOT4_ONLY:
        assert not re.search(pattern, g3, re.M), f"Godot 3 {name} uses Godot 4 API {pattern}"


def _qmul(a, b):
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz)


def test_godot3_head_turns_about_the_character_axes_whatever_the_bone_rests(godot3, eng):
    """With rotated Hips and Head rests, the head's skeleton-space rotation change
    (global pose * inverse(global rest)) is exactly faced's glTF head quaternion."""
    from faced.channels import euler_to_quat
    from faced.testing import DaemonProcess

    port = eng.free_udp_port()
    extra = "[sources.constant]\nweights = { headYaw = 25.0, headPitch = 12.0, headRoll = -8.0 }\n"
    with receive(eng, godot3, port, 100000, ["jawOpen"], "twisted") as proc:
        lines = proc.json_lines(60)
        next(lines)
        want = euler_to_quat(25.0, 12.0, -8.0)
        with DaemonProcess(extra=extra, disable=("idle",), vmc_ports=[port]):
            for f in lines:
                if "head_global" not in f:
                    continue
                g = [from_bits(v) for v in f["head_global"]]
                r = [from_bits(v) for v in f["head_global_rest"]]
                r_inv = (-r[0], -r[1], -r[2], r[3])
                delta = _qmul(g, r_inv)
                delta = delta if delta[3] >= 0 else tuple(-x for x in delta)
                if max(abs(a - b) for a, b in zip(delta, want)) < 1e-4:
                    break
            else:
                raise AssertionError(proc.stderr)
    assert r != pytest.approx([0, 0, 0, 1], abs=1e-3)  # the rests really are twisted
    assert list(delta) == pytest.approx(list(want), abs=1e-4)


def test_godot3_vrm_like_rest_pose_keeps_its_shape_and_eyes_return_to_rest(godot3, eng):
    """A VRM-like humanoid skeleton in Godot 3 fed by the live daemon: head and eyes turn
    by faced's own glTF quaternions about the character's axes while every bone stays at
    its rest position (nothing collapses onto a parent), the stream carries both eyes in
    every bundle at the template's rest offsets, and when gaze stops being driven the eyes
    ease back to their rest rotation."""
    from faced.channels import euler_to_quat
    from faced.testing import DaemonProcess

    def quat(v):
        q = [from_bits(x) for x in v]
        return q if q[3] >= 0 else [-x for x in q]

    def delta(entry):
        g, r = quat(entry["rotation"]), quat(entry["rest_rotation"])
        d = _qmul(g, (-r[0], -r[1], -r[2], r[3]))
        return list(d) if d[3] >= 0 else [-x for x in d]

    def eye(f, side="LeftEye"):
        """The eye's turn relative to the head (VMC eye rotations are local to the head)."""
        h = delta(f["globals"]["Head"])
        d = _qmul((-h[0], -h[1], -h[2], h[3]), delta(f["globals"][side]))
        return list(d) if d[3] >= 0 else [-x for x in d]

    port = eng.free_udp_port()
    extra = ("[sources.constant]\nfade_ms = 0\n"
             "weights = { headYaw = 20.0, headPitch = 5.0, eyeYawLeft = 15.0, eyePitchLeft = 10.0, "
             "eyeYawRight = 15.0, eyePitchRight = 10.0 }\n")
    want_head = list(euler_to_quat(20.0, 5.0, 0.0))
    want_eye = list(euler_to_quat(15.0, 10.0, 0.0))
    with receive(eng, godot3, port, 100000, ["jawOpen"], "vrm") as proc:
        lines = proc.json_lines(90)
        assert next(lines) == {"listening": port}
        with DaemonProcess(extra=extra, disable=("idle",), vmc_ports=[port]) as daemon:
            looking = None
            for f in lines:
                if "globals" in f and max(abs(a - b) for a, b in zip(eye(f), want_eye)) < 1e-4:
                    looking = f
                    break
            assert looking is not None, proc.stderr
            reply = daemon.ctl("constant.set", replace=True, weights={"headYaw": 20.0, "headPitch": 5.0})
            assert reply["ok"], reply
            frames_after = []
            for f in lines:
                if "globals" not in f:
                    continue
                frames_after.append(f)
                if max(abs(a - b) for a, b in zip(eye(f), [0, 0, 0, 1])) < 1e-4:
                    break
            else:
                raise AssertionError(proc.stderr)
    g = looking["globals"]
    assert delta(g["Head"]) == pytest.approx(want_head, abs=1e-4)
    assert eye(looking, "RightEye") == pytest.approx(want_eye, abs=1e-4)
    head = [from_bits(x) for x in g["Head"]["origin"]]
    assert head == pytest.approx([from_bits(x) for x in g["Head"]["rest_origin"]], abs=1e-5)
    assert head[1] == pytest.approx(0.85 + 0.1594 + 0.1198 + 0.2875 + 0.1417, abs=1e-4)
    # the eyes turned with the head but kept their rest offset from it (nothing collapsed)
    for side in ("LeftEye", "RightEye"):
        o = [from_bits(x) for x in g[side]["origin"]]
        assert math.dist(o, head) == pytest.approx(math.hypot(0.0283, 0.0354), abs=1e-5), side
        assert o[1] > head[1] + 0.03
    # what faced sent: both eyes in every bundle, at the template's rest offsets (Unity frame)
    for f in [looking, *frames_after]:
        assert set(f["bones"]) == {"Head", "LeftEye", "RightEye"}
        assert [from_bits(x) for x in f["bones"]["LeftEye"][:3]] == pytest.approx([-0.0283, 0.0354, 0.0], abs=1e-6)
    # easing, not snapping: the first frames after gaze was dropped are between look and rest
    mid = [eye(f)[3] for f in frames_after[:-1]]
    assert mid and any(want_eye[3] + 1e-4 < w < 1 - 1e-4 for w in mid)
