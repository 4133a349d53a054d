"""The frame -> VMC mapping (pure): rest positions, eyes in every bundle easing to rest,
the whole-body option, decoded with python-osc (a decoder faced did not write)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pythonosc.osc_bundle import OscBundle

from faced import channels, profiles
from faced.core.frame import FusedFrame
from faced.wire.vmc import BODY_BONES, TEMPLATE_HUMANOID, BoneRest, RestPose, VmcMapper, quat_mul


def frame(mono: float, gaze: tuple[float, float, float, float] | None = None, **values: float) -> FusedFrame:
    v = np.zeros(channels.N_CHANNELS)
    covered = np.zeros(channels.N_CHANNELS, dtype=bool)
    for k, x in values.items():
        v[channels.INDEX[k]] = x
        covered[channels.INDEX[k]] = True
    if gaze is not None:
        for k, x in zip(("eyeYawLeft", "eyePitchLeft", "eyeYawRight", "eyePitchRight"), gaze):
            v[channels.INDEX[k]] = x
            covered[channels.INDEX[k]] = True
    return FusedFrame(1, 1.7e9 + mono, mono, v, covered, {}, {})


def bones_of(data: bytes) -> dict[str, list[float]]:
    out = {}
    for m in OscBundle(data):
        if m.address == "/VMC/Ext/Bone/Pos":
            assert m.params[0] not in out
            out[m.params[0]] = list(m.params[1:])
    return out


def mapper(**kw) -> VmcMapper:
    p = profiles.load("arkit")
    return VmcMapper(p.outputs, p.apply, **kw)


def f32(x: float) -> float:
    return float(np.float32(x))


def test_face_bones_carry_the_template_rest_positions():
    data = mapper(t0=0.0).encode(frame(1.0, headYaw=20.0))
    b = bones_of(data)
    assert list(b) == ["Head", "LeftEye", "RightEye"]
    # VRM Add-on for Blender defaults (1.70 m, 8 heads): the head sits 2/3 of a head above
    # the neck's root, the eyes a fifth of 2/3 head to each side and 1/6 head above it.
    head_size = 1.70 / 8
    assert b["Head"][:3] == pytest.approx([0.0, head_size * 2 / 3, 0.0], abs=1e-4)
    assert b["LeftEye"][:3] == pytest.approx([-head_size * 2 / 3 / 5, head_size / 6, 0.0], abs=1e-4)
    assert b["RightEye"][:3] == pytest.approx([head_size * 2 / 3 / 5, head_size / 6, 0.0], abs=1e-4)
    # yaw 20 about glTF +Y is (0, -sin 10, 0, cos 10) in Unity's mirrored frame
    assert b["Head"][3:] == pytest.approx([0.0, -math.sin(math.radians(10)), 0.0, math.cos(math.radians(10))],
                                          abs=1e-6)
    assert b["LeftEye"][3:] == [0.0, 0.0, 0.0, 1.0]


def test_eyes_are_in_every_bundle_and_ease_back_to_rest():
    m = mapper(ease_s=0.1)
    looking = bones_of(m.encode(frame(0.0, gaze=(20.0, 10.0, 20.0, 10.0))))
    s = math.sin(math.radians(10))
    assert looking["LeftEye"][4] == pytest.approx(-s * math.cos(math.radians(5)), abs=1e-3)
    ws = [looking["LeftEye"][6]]
    for i in range(1, 31):       # gaze lost: 30 frames at 100 Hz
        b = bones_of(m.encode(frame(i * 0.01)))
        assert set(b) == {"Head", "LeftEye", "RightEye"}
        ws.append(b["LeftEye"][6])
    # w rises toward 1 without a jump: the first step moves a tenth of the way (1 - e^-0.1)
    assert all(b >= a for a, b in zip(ws, ws[1:]))
    assert m.eye_angles[0] == pytest.approx(20.0 * math.exp(-0.3 / 0.1), rel=1e-6)
    assert ws[-1] > 0.9999 and ws[1] < 0.99


def test_eyes_off_sends_head_only():
    b = bones_of(mapper(eyes=False).encode(frame(0.0, gaze=(5.0, 0.0, 5.0, 0.0))))
    assert list(b) == ["Head"]


def test_body_sends_every_humanoid_bone_at_rest_after_the_face():
    b = bones_of(mapper(body=True).encode(frame(0.0)))
    assert list(b) == ["Head", "LeftEye", "RightEye", *BODY_BONES]
    table = dict(TEMPLATE_HUMANOID)
    for name in BODY_BONES:
        assert b[name][:3] == pytest.approx(list(table[name]), abs=1e-6)
        assert b[name][3:] == [0.0, 0.0, 0.0, 1.0]
    # the head bone's root of a 1.70 m, 8-head body: the top less a head plus half a neck
    up = sum(table[n][1] for n in ("Hips", "Spine", "Chest", "Neck", "Head"))
    head = 1.70 / 8
    assert up == pytest.approx(1.70 - head + head * 2 / 3 / 2, abs=2e-4)


def test_avatar_rest_rotation_is_composed_before_the_animation():
    rest = quat_mul((0.0, 0.0, math.sin(0.25), math.cos(0.25)), (0.0, 0.0, 0.0, 1.0))
    pose = RestPose({"Head": BoneRest((0.01, 0.2, 0.03), rest)}, "test")
    b = bones_of(mapper(rest=pose).encode(frame(0.0, headYaw=30.0)))
    assert b["Head"][:3] == pytest.approx([0.01, 0.2, 0.03], abs=1e-6)
    anim = channels.gltf_to_unity_quat(channels.euler_to_quat(30.0, 0.0, 0.0))
    assert b["Head"][3:] == pytest.approx(list(quat_mul(rest, anim)), abs=1e-6)
    assert b["LeftEye"][:3] == pytest.approx([-0.0283, 0.0354, 0.0], abs=1e-6)  # not in the avatar: template


def test_time_counts_from_the_first_frame():
    m = mapper()
    first = OscBundle(m.encode(frame(50.0)))
    second = OscBundle(m.encode(frame(50.5)))
    t = [next(x.params[0] for x in b if x.address == "/VMC/Ext/T") for b in (first, second)]
    assert t == [0.0, 0.5]


def _reference_bundle(m: VmcMapper, fr: FusedFrame, eyes: tuple[float, ...]) -> bytes:
    """The bundle spelled message by message with the generic OSC encoder (faced.wire.osc
    message/bundle): what the prepared layout must equal byte for byte."""
    from faced.wire import osc

    v = fr.values
    rest = m.rest.bones
    head = channels.gltf_to_unity_quat(channels.euler_to_quat(*v[channels.HEAD_SLICE].tolist()))
    rots = {"Head": quat_mul(rest["Head"].rotation, head)}
    if m.eyes:
        for bone, (yaw, pitch) in (("LeftEye", eyes[:2]), ("RightEye", eyes[2:])):
            q = channels.gltf_to_unity_quat(channels.euler_to_quat(yaw, pitch, 0.0))
            rots[bone] = quat_mul(rest[bone].rotation, q)
    msgs = [osc.message("/VMC/Ext/OK", 1), osc.message("/VMC/Ext/T", fr.mono - m.t0)]
    msgs += [osc.message("/VMC/Ext/Blend/Val", n, float(x))
             for n, x in zip(profiles.load("arkit").outputs, v[:channels.N_ARKIT])]
    msgs.append(osc.message("/VMC/Ext/Blend/Apply"))
    for bone in m.bones:
        r = rest[bone]
        msgs.append(osc.message("/VMC/Ext/Bone/Pos", bone, *map(float, r.position), *rots.get(bone, r.rotation)))
    return osc.bundle(msgs)


_TURNED = RestPose({"Head": BoneRest((0.0, 0.1, 0.0), (0.0, 0.38268343, 0.0, 0.92387953)),
                    "LeftEye": BoneRest((-0.03, 0.04, 0.0), (0.1, 0.0, 0.0, 0.99498744))})


@pytest.mark.parametrize("kw", [{}, {"body": True}, {"eyes": False}, {"rest": _TURNED}])
def test_bundles_equal_the_generic_encoding_byte_for_byte(kw):
    rng = np.random.default_rng(5)
    m = mapper(t0=0.0, ease_s=0.0, **kw)   # no easing: gaze lost means eyes at rest at once
    for k in range(40):
        known = k % 3 != 2
        gaze = tuple(rng.uniform(-30, 30, 4)) if known else None
        fr = frame(0.1 * k, gaze, **dict(zip(channels.ARKIT_NAMES, rng.uniform(0, 1, 52))),
                   headYaw=rng.uniform(-40, 40), headPitch=rng.uniform(-30, 30), headRoll=float(k % 2) * 10.0)
        eyes = gaze if gaze is not None else (0.0, 0.0, 0.0, 0.0)
        assert m.encode(fr) == _reference_bundle(m, fr, eyes), k
