"""The Unity package: its plain-C# core compiled with mcs and run with mono.

VMC packets are built with python-osc (a library we did not write) and sent over real UDP
on loopback; the C# receiver prints what it decoded, which is compared with what was sent.
"""

from __future__ import annotations

import json
import re
import subprocess
from pathlib import Path

import pytest

from faced._version import __version__

ROOT = Path(__file__).resolve().parents[2]
PACKAGE = ROOT / "clients" / "unity" / "com.faced.receiver"
CORE = sorted((PACKAGE / "Runtime" / "Core").glob("*.cs"))
CLI_SOURCE = ROOT / "clients" / "unity" / "tests" / "FacedCoreCli.cs"


@pytest.fixture(scope="session")
def cli(tmp_path_factory, eng) -> list[str]:
    mcs = eng.require_tool("mcs")
    mono = eng.require_tool("mono")
    out = tmp_path_factory.mktemp("unity") / "FacedCoreCli.exe"
    res = subprocess.run([mcs, "-warnaserror+", "-langversion:7.2", f"-out:{out}", str(CLI_SOURCE),
                          *map(str, CORE)], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stdout + res.stderr
    return [mono, "--debug", str(out)]


def run_cli(cli: list[str], *args: str) -> list[dict]:
    res = subprocess.run([*cli, *args], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stdout + res.stderr
    return [json.loads(line) for line in res.stdout.splitlines() if line.startswith("{")]


def test_core_has_no_unityengine_reference(cli):
    # The cli fixture compiled Runtime/Core with mcs and no UnityEngine assembly at all.
    assert CORE, "Runtime/Core has no C# files"
    for path in CORE:
        text = re.sub(r"//.*", "", path.read_text())  # comments may say "no UnityEngine"
        assert not re.search(r"\busing\s+UnityEngine|UnityEngine\.", text), f"{path.name} uses UnityEngine"
    asmdef = json.loads((PACKAGE / "Runtime" / "Core" / "Faced.Receiver.Core.asmdef").read_text())
    assert asmdef["noEngineReferences"] is True
    runtime = json.loads((PACKAGE / "Runtime" / "Faced.Receiver.asmdef").read_text())
    assert runtime["references"] == [asmdef["name"]]


def test_unity_scripts_parse(eng):
    mcs = eng.require_tool("mcs")
    scripts = [PACKAGE / "Runtime" / "FacedReceiver.cs", *sorted((PACKAGE / "Samples~").rglob("*.cs"))]
    for path in scripts:
        res = subprocess.run([mcs, "--parse", str(path)], capture_output=True, text=True, timeout=60)
        assert res.returncode == 0, f"{path.name}: {res.stdout}{res.stderr}"


def test_unity_scripts_type_check_against_the_engine_surface(eng, tmp_path):
    """FacedReceiver.cs and the sample compile with the core and a declaration-only
    stand-in for the UnityEngine members they use (clients/unity/tests/UnityEngineSurface.cs),
    so their use of the core's API and of C# is checked; nothing is run."""
    mcs = eng.require_tool("mcs")
    scripts = [PACKAGE / "Runtime" / "FacedReceiver.cs", *sorted((PACKAGE / "Samples~").rglob("*.cs"))]
    res = subprocess.run([mcs, "-warnaserror+", "-langversion:7.2", "-target:library",
                          f"-out:{tmp_path / 'check.dll'}", str(ROOT / "clients/unity/tests/UnityEngineSurface.cs"),
                          *map(str, CORE), *map(str, scripts)], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stdout + res.stderr


def test_package_manifest():
    manifest = json.loads((PACKAGE / "package.json").read_text())
    assert re.fullmatch(r"[a-z0-9-]+(\.[a-z0-9-]+){2,}", manifest["name"]), manifest["name"]
    assert manifest["version"] == __version__, "package.json version must follow faced/_version.py"
    assert re.fullmatch(r"\d{4}\.\d", manifest["unity"])
    for sample in manifest["samples"]:
        assert (PACKAGE / sample["path"]).is_dir(), sample


def test_every_asset_has_a_unique_meta():
    import importlib.util

    spec = importlib.util.spec_from_file_location("make_meta", ROOT / "clients" / "unity" / "make_meta.py")
    make_meta = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(make_meta)
    guids = {}
    for asset in make_meta.assets(PACKAGE):
        meta = asset.with_name(asset.name + ".meta")
        assert meta.is_file(), f"{asset.relative_to(PACKAGE)} has no .meta (run clients/unity/make_meta.py)"
        m = re.search(r"^guid: ([0-9a-f]{32})$", meta.read_text(), re.MULTILINE)
        assert m, meta
        assert m.group(1) not in guids, f"{asset} and {guids.get(m.group(1))} share a GUID"
        guids[m.group(1)] = asset
    stray = [m for m in PACKAGE.rglob("*.meta") if not m.with_name(m.name[:-5]).exists()]
    assert not stray, stray


def test_name_keys(cli, eng):
    (got,) = run_cli(cli, "keys", *eng.NAME_KEYS)
    assert got == eng.NAME_KEYS


def test_decodes_python_osc_bundles(cli, eng, tmp_path):

    weights = {"jawOpen": 0.1, "eyeBlink_L": 0.7, "mouthSmileLeft": 1.0}
    vmc = tmp_path / "vmc.bin"
    vmc.write_bytes(eng.vmc_bundle(weights, 12.5, head=(0, 1.5, 0, 0.1, 0.2, 0.3, 0.927),
                                   eyes=((0, 0, 0, 0, 0.1, 0, 0.995), (0, 0, 0, 0, -0.1, 0, 0.995))))
    # Every OSC type python-osc writes, inside a nested bundle.
    nested = tmp_path / "nested.bin"
    nested.write_bytes(eng.nested_types_bundle([
        (7, "i"), (2.5, "f"), ("héllo", "s"), (b"\x01\x02\x03", "b"), (2**40, "h"), (1.25, "d"),
        (True, "T"), (False, "F"), (None, "N")]))

    got_vmc, got_nested = run_cli(cli, "decode", str(vmc), str(nested))
    frame = got_vmc["frame"]
    f32 = eng.float32
    assert {k: f32(v) for k, v in frame["weights"].items()} == {k: f32(v) for k, v in weights.items()}
    assert frame["t"] == 12.5 and frame["loaded"] == 1
    assert [f32(x) for x in frame["head"]] == [f32(x) for x in (0, 1.5, 0, 0.1, 0.2, 0.3, 0.927)]
    assert f32(frame["left_eye"][4]) == f32(0.1) and f32(frame["right_eye"][4]) == f32(-0.1)
    assert [m["address"] for m in got_vmc["messages"]] == (
        ["/VMC/Ext/OK", "/VMC/Ext/T"] + ["/VMC/Ext/Blend/Val"] * 3
        + ["/VMC/Ext/Blend/Apply"] + ["/VMC/Ext/Bone/Pos"] * 3)

    first, types = got_nested["messages"]
    assert first == {"address": "/first", "tags": "", "args": []}
    assert types["tags"] == "ifsbhdTFN"
    assert types["args"] == [7, 2.5, "héllo", "AQID", 2**40, 1.25, True, False, None]


def test_bad_packets_get_clear_errors(cli, eng, tmp_path):
    files = []
    for name, (data, _) in eng.BAD_PACKETS.items():
        p = tmp_path / f"{name}.bin"
        p.write_bytes(data)
        files.append(str(p))
    results = run_cli(cli, "decode", *files)
    for (name, (_, expected)), got in zip(eng.BAD_PACKETS.items(), results):
        assert "error" in got, f"{name}: decoded {got}"
        assert expected in got["error"], f"{name}: {got['error']}"


def test_wrong_vmc_types_are_rejected_not_applied(cli, tmp_path):
    from pythonosc.osc_bundle_builder import IMMEDIATELY, OscBundleBuilder
    from pythonosc.osc_message_builder import OscMessageBuilder

    b = OscBundleBuilder(IMMEDIATELY)
    for name, value, tags in [("jawOpen", 0.5, "sf"), ("mouthClose", 1.0, "sd"), ("cheekPuff", 1, "si")]:
        m = OscMessageBuilder("/VMC/Ext/Blend/Val")
        m.add_arg(name, "s")
        m.add_arg(value, tags[1])
        b.add_content(m.build())
    b.add_content(OscMessageBuilder("/VMC/Ext/Blend/Apply").build())
    p = tmp_path / "typed.bin"
    p.write_bytes(b.build().dgram)
    (got,) = run_cli(cli, "decode", str(p))
    assert got["frame"]["weights"] == {"jawOpen": 0.5}


def test_receives_live_udp_stream(cli, eng):
    weights = {"jawOpen": 0.625, "eyeBlinkLeft": 0.25, "browInnerUp": 0.875, "mouthSmile_R": 0.5}
    head = (0.0, 0.0, 0.0, 0.0, 0.258819, 0.0, 0.9659258)  # 30 degrees about Unity's +Y
    packet = eng.vmc_bundle(weights, 3.25, head=head)
    with eng.child([*cli, "receive", "0", "5", "30"]) as proc:
        lines = proc.json_lines(30, until=lambda o: "done" in o)
        port = next(lines)["listening"]
        with eng.Sender(port, packet, rate_hz=200):
            frames = [o for o in lines if "weights" in o]
        assert proc.proc.wait(10) == 0, proc.stderr
    done = json.loads(proc.all_lines[-1])["done"]
    assert len(frames) == 5 and done["errors"] == 0 and done["rejected"] == 0
    f32 = eng.float32
    for f in frames:
        assert {k: f32(v) for k, v in f["weights"].items()} == {k: f32(v) for k, v in weights.items()}
        assert [f32(x) for x in f["head"]] == [f32(x) for x in head]
        assert f["t"] == 3.25
    assert [f["seq"] for f in frames] == sorted(f["seq"] for f in frames)


def test_golden_vectors(cli, eng):
    vectors = eng.golden_osc_vectors()
    assert vectors, "protocol/golden has no OSC vectors"
    results = run_cli(cli, "decode", *(str(p) for p, _ in vectors))
    for (path, desc), got in zip(vectors, results):
        eng.check_golden_osc(path, desc, got)


def test_receives_the_live_daemon(cli, eng):
    """faced's own vmc sink -> the C# receiver: weights set through the control endpoint
    arrive exactly (float32), all 52 names are present, the head is the converted yaw."""
    import math

    from faced.channels import ARKIT_NAMES
    from faced.testing import DaemonProcess

    f32 = eng.float32
    with eng.child([*cli, "receive", "0", "1000000", "90"]) as proc:
        lines = proc.json_lines(90)
        port = next(lines)["listening"]
        extra = "[sources.constant]\nweights = { jawOpen = 0.625, eyeBlink_L = 0.25, headYaw = 20.0 }\n"
        with DaemonProcess(extra=extra, disable=("idle",), vmc_ports=[port]) as daemon:
            def wait_for(expected: dict[str, float]) -> dict:
                for frame in lines:
                    if "weights" not in frame:
                        continue
                    w = frame["weights"]
                    if all(f32(w.get(k, -1)) == f32(v) for k, v in expected.items()):
                        return frame
                raise AssertionError(f"receiver ended before {expected}: {proc.stderr}")

            first = wait_for({"jawOpen": 0.625, "eyeBlinkLeft": 0.25})
            reply = daemon.ctl("constant.set", weights={"jawOpen": 0.125, "mouthSmileRight": 0.75,
                                                        "browInnerUp": 1.0}, replace=True)
            assert reply["ok"], reply
            second = wait_for({"jawOpen": 0.125, "mouthSmileRight": 0.75, "browInnerUp": 1.0,
                               "eyeBlinkLeft": 0.0})
    assert set(first["weights"]) == set(ARKIT_NAMES)
    others = [k for k in ARKIT_NAMES if k not in ("jawOpen", "eyeBlinkLeft")]
    assert all(first["weights"][k] == 0.0 for k in others)
    assert first["loaded"] == 1 and second["t"] > first["t"] > 0
    # yaw 20 about glTF +Y is (0, sin 10, 0, cos 10); Unity's frame flips y and z.
    half = math.radians(10)
    assert first["head"][3:] == pytest.approx([0.0, -math.sin(half), 0.0, math.cos(half)], abs=1e-6)
    assert second["head"][3:] == pytest.approx([0.0, 0.0, 0.0, 1.0], abs=1e-6)  # headYaw no longer set


def test_golden_frame_bodies(cli, eng):
    vectors = eng.golden_frame_vectors()
    assert vectors, "protocol/golden has no zmq frame vectors"
    results = run_cli(cli, "frame", *(str(p) for p, _ in vectors))
    for (path, desc), got in zip(vectors, results):
        body = desc["body"]
        assert "error" not in got, f"{path.name}: {got['error']}"
        assert (got["v"], got["seq"], got["t"]) == (body["v"], body["seq"], body["t"])
        assert got["weights"] == body["weights"]  # float64 on the wire, printed exactly
        assert list(got["weights"]) == list(body["weights"])  # order kept
        assert got["head"] == body["head"]
        if "gaze" in body:
            assert got["gaze"] == body["gaze"]
        else:
            assert got["gaze"] is None
        assert got["regions"] == body["sources"]["regions"]


def test_bad_frame_bodies_get_clear_errors(cli, eng, tmp_path):
    import msgpack

    (path, desc), *_ = eng.golden_frame_vectors()
    body = desc["body"]
    cases = {
        "newer": (msgpack.packb({**body, "v": 2}), "version 2 is newer than this decoder's 1"),
        "truncated": (path.read_bytes()[:-7], "truncated msgpack"),
        "no_head": (msgpack.packb({k: v for k, v in body.items() if k != "head"}), "head is missing"),
        "bad_weight": (msgpack.packb({**body, "weights": {"jawOpen": "wide"}}),
                       'weights.jawOpen is the string "wide", expected a number'),
        "not_map": (msgpack.packb([1, 2]), "expected a map"),
        "extension": (msgpack.packb(msgpack.ExtType(5, b"x")), "not supported"),
    }
    files = []
    for name, (data, _) in cases.items():
        p = tmp_path / f"{name}.bin"
        p.write_bytes(data)
        files.append(str(p))
    for (name, (_, expected)), got in zip(cases.items(), run_cli(cli, "frame", *files)):
        assert expected in got.get("error", ""), f"{name}: {got}"
    # Unknown keys are ignored (protocol/README.md, Versioning).
    extra = tmp_path / "extra.bin"
    extra.write_bytes(msgpack.packb({**body, "future_key": {"a": [1, 2.5, None, True]}}))
    (got,) = run_cli(cli, "frame", str(extra))
    assert got["seq"] == body["seq"]


def test_receiver_survives_a_daemon_restart(cli, eng):
    """UDP has no connection: the same receiver takes the stream of a new daemon."""
    from faced.testing import DaemonProcess

    f32 = eng.float32
    with eng.child([*cli, "receive", "0", "1000000", "90"]) as proc:
        lines = proc.json_lines(90)
        port = next(lines)["listening"]

        def wait_jaw(value: float) -> dict:
            for frame in lines:
                if f32(frame.get("weights", {}).get("jawOpen", -1)) == f32(value):
                    return frame
            raise AssertionError(proc.stderr)

        for value in (0.25, 0.75):
            extra = f"[sources.constant]\nweights = {{ jawOpen = {value} }}\n"
            with DaemonProcess(extra=extra, disable=("idle",), vmc_ports=[port]):
                got = wait_jaw(value)
            assert got["loaded"] == 1


def test_bad_datagrams_are_counted_and_the_stream_goes_on(cli, eng):
    good = eng.vmc_bundle({"jawOpen": 0.5}, 1.0)
    garbage = [b"\x00\x01garbage", good[:-9], b"/VMC/Ext/Blend/Val\x00\x00,sf\x00"]
    with eng.child([*cli, "receive", "0", "5", "30"]) as proc:
        lines = proc.json_lines(30, until=lambda o: "done" in o)
        port = next(lines)["listening"]
        with eng.Sender(port, [garbage[0], good, garbage[1], garbage[2]], rate_hz=200):
            frames = [o for o in lines if "weights" in o]
    done = json.loads(proc.all_lines[-1])["done"]
    assert len(frames) == 5 and all(f["weights"] == {"jawOpen": 0.5} for f in frames)
    assert done["errors"] >= 3 and done["last_error"].startswith("bad datagram")
