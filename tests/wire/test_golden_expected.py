"""The golden vectors against an expectation derived without faced's encoders.

tests/wire/test_golden.py checks that faced's encoders still make the golden bytes; this
file checks that those bytes are RIGHT: each vector is rebuilt from the frame described
in protocol/README.md ("Golden vectors") with python-osc's builder (OSC; bones at the template rest pose) and read with
msgpack (ZeroMQ), head and eye quaternions from scipy's rotations in the documented
convention (q = q_yaw(+Y) * q_pitch(-X) * q_roll(+Z), glTF; Unity = (x, -y, -z, w)), and
the VRM weights computed by hand from the vrm preset table."""

from __future__ import annotations

import json
from pathlib import Path

import msgpack
import numpy as np
import pytest
from pythonosc.osc_bundle import OscBundle
from pythonosc.osc_bundle_builder import IMMEDIATELY, OscBundleBuilder
from pythonosc.osc_message_builder import OscMessageBuilder
from scipy.spatial.transform import Rotation

GOLDEN = Path(__file__).resolve().parents[2] / "protocol" / "golden"

# ARKit's 52 names in the order of protocol/README.md (Apple's list, left before right)
ARKIT = ("eyeBlinkLeft eyeLookDownLeft eyeLookInLeft eyeLookOutLeft eyeLookUpLeft eyeSquintLeft eyeWideLeft "
         "eyeBlinkRight eyeLookDownRight eyeLookInRight eyeLookOutRight eyeLookUpRight eyeSquintRight eyeWideRight "
         "jawForward jawLeft jawRight jawOpen mouthClose mouthFunnel mouthPucker mouthLeft mouthRight "
         "mouthSmileLeft mouthSmileRight mouthFrownLeft mouthFrownRight mouthDimpleLeft mouthDimpleRight "
         "mouthStretchLeft mouthStretchRight mouthRollLower mouthRollUpper mouthShrugLower mouthShrugUpper "
         "mouthPressLeft mouthPressRight mouthLowerDownLeft mouthLowerDownRight mouthUpperUpLeft mouthUpperUpRight "
         "browDownLeft browDownRight browInnerUp browOuterUpLeft browOuterUpRight cheekPuff cheekSquintLeft "
         "cheekSquintRight noseSneerLeft noseSneerRight tongueOut").split()
# the golden frame (tools/make_golden.py, protocol/README.md)
SET = {"jawOpen": 0.5, "mouthSmileLeft": 0.25, "mouthSmileRight": 0.75, "eyeBlinkLeft": 1.0, "browInnerUp": 0.125}
WEIGHTS = {n: SET.get(n, 0.0) for n in ARKIT}
HEAD = (10.0, -5.0, 2.5)                       # yaw, pitch, roll in degrees
# every bundle carries Head and both eyes at the template humanoid's local rest positions
# (Unity metres; the VRM Add-on for Blender's default armature, faced/wire/vmc.py)
REST_POSITION = {"Head": (0.0, 0.1417, 0.0), "LeftEye": (-0.0283, 0.0354, 0.0), "RightEye": (0.0283, 0.0354, 0.0)}
EYES = {"left": (5.0, -2.0), "right": (4.0, -2.0)}
# vrm preset = sum of coefficient x ARKit weight, by hand: A = jawOpen; Blink_L = eyeBlinkLeft;
# Joy = 0.5 (smileL + smileR) = 0.5; Sorrow = 0.35 (frownL + frownR) + 0.3 browInnerUp = 0.0375
VRM = {"A": 0.5, "I": 0.0, "U": 0.0, "E": 0.0, "O": 0.0, "Blink_L": 1.0, "Blink_R": 0.0, "Joy": 0.5,
       "Angry": 0.0, "Sorrow": 0.0375, "Fun": 0.0, "LookUp": 0.0, "LookDown": 0.0, "LookLeft": 0.0, "LookRight": 0.0}


def gltf_quat(yaw: float, pitch: float, roll: float) -> list[float]:
    """Intrinsic Y, then X, then Z: q_yaw(+Y) * q_pitch(-X) * q_roll(+Z) as (x, y, z, w)."""
    return Rotation.from_euler("YXZ", [yaw, -pitch, roll], degrees=True).as_quat().tolist()


def unity(q: list[float]) -> list[float]:
    x, y, z, w = q
    return [x, -y, -z, w]


def message(address: str, *args: tuple[object, str]) -> bytes:
    b = OscMessageBuilder(address=address)
    for value, tag in args:
        b.add_arg(value, tag)
    return b.build()


def vmc_bundle(weights: dict[str, float], t: float, gaze: bool) -> bytes:
    """The bundle protocol/README.md describes, built by python-osc."""
    bb = OscBundleBuilder(IMMEDIATELY)
    bb.add_content(message("/VMC/Ext/OK", (1, "i")))
    bb.add_content(message("/VMC/Ext/T", (t, "f")))
    for name, value in weights.items():
        bb.add_content(message("/VMC/Ext/Blend/Val", (name, "s"), (value, "f")))
    bb.add_content(message("/VMC/Ext/Blend/Apply"))
    rest = [0.0, 0.0, 0.0, 1.0]                     # eyes at rest while no gaze is known
    bones = [("Head", unity(gltf_quat(*HEAD))),
             ("LeftEye", unity(gltf_quat(*EYES["left"], 0.0)) if gaze else rest),
             ("RightEye", unity(gltf_quat(*EYES["right"], 0.0)) if gaze else rest)]
    for bone, q in bones:
        bb.add_content(message("/VMC/Ext/Bone/Pos", (bone, "s"), *((c, "f") for c in (*REST_POSITION[bone], *q))))
    return bb.build().dgram


def messages(data: bytes) -> list[tuple[str, list]]:
    b = OscBundle(data)
    return [(m.address, list(m.params)) for m in b]


@pytest.mark.parametrize("name,weights,t,gaze", [
    ("vmc_arkit", WEIGHTS, 1.0, False),
    ("vmc_arkit_gaze", WEIGHTS, 1.25, True),
    ("vmc_vrm", VRM, 1.0, False),
])
def test_vmc_vector_is_the_documented_bundle(name, weights, t, gaze):
    got = (GOLDEN / f"{name}.bin").read_bytes()
    want = vmc_bundle(weights, t, gaze)
    assert OscBundle.dgram_is_bundle(got) and int.from_bytes(got[8:16], "big") == 1   # timetag: immediately
    g, w = messages(got), messages(want)
    assert [a for a, _ in g] == [a for a, _ in w]
    for (addr, ga), (_, wa) in zip(g, w):           # float32 on the wire: compare at float32
        assert [np.float32(x) if isinstance(x, float) else x for x in ga] == \
               [np.float32(x) if isinstance(x, float) else x for x in wa], addr
    assert got == want                               # and byte for byte
    # the checked-in JSON says the same
    doc = json.loads((GOLDEN / f"{name}.json").read_text())
    assert [(m["address"], m["args"]) for m in doc["messages"]] == g


def expected_frame(seq: int, t: float, gaze: bool) -> dict:
    out = {"v": 1, "seq": seq, "t": t, "weights": WEIGHTS,
           "head": {"yaw": HEAD[0], "pitch": HEAD[1], "roll": HEAD[2], "quat": gltf_quat(*HEAD)},
           "sources": {"regions": {"eyes": "idle", "brows": "constant", "jaw": "constant", "mouth": "constant",
                                   "cheeks": None, "nose": None, "tongue": None, "head": "idle", "gaze": None},
                       "alpha": {"idle": 1.0, "constant": 1.0}}}
    if gaze:
        out["gaze"] = {side: {"yaw": y, "pitch": p} for side, (y, p) in EYES.items()}
    else:
        out["extra"] = {"rig": {"point": [0.25, -0.5], "rig": "emotions"}}
    return out


@pytest.mark.parametrize("name,seq,t,gaze", [("zmq_frame", 42, 1765584000.25, False),
                                              ("zmq_frame_gaze", 43, 1765584000.5, True)])
def test_zmq_vector_is_the_documented_map(name, seq, t, gaze):
    body = msgpack.unpackb((GOLDEN / f"{name}.bin").read_bytes(), raw=False)
    want = expected_frame(seq, t, gaze)
    quat = body["head"].pop("quat")
    assert quat == pytest.approx(want["head"].pop("quat"), abs=1e-12)
    assert set(body["sources"]["regions"]) == set(want["sources"]["regions"])
    assert body == want
    assert list(body["weights"]) == ARKIT            # in the documented order
    assert json.loads((GOLDEN / f"{name}.json").read_text())["body"]["seq"] == seq
