"""faced's live VMC stream follows the rules existing receivers document.

EVMC4U (Unity) accepts only float32 ('f') values, looks names up case-insensitively and
drops packets when more than 30 /VMC/Ext/T arrive in one Unity frame, so a sender must
send one /VMC/Ext/T per output frame; the reference sender bundles every Blend/Val and
then Blend/Apply.  GodotXRVmcTracker (Godot 4) looks names up exactly, in the capitalised
ARKit spelling (EyeBlinkLeft).  The stream is decoded with python-osc, a library we did
not write.
"""

from __future__ import annotations

import math
import socket
import time

import pytest

from faced.channels import ARKIT_NAMES


def osc_typetags(dgram: bytes) -> str:
    """The type tags of one message, read with python-osc's own string parser."""
    from pythonosc.parsing import osc_types

    _, index = osc_types.get_string(dgram, 0)
    if index >= len(dgram):
        return ""
    tags, _ = osc_types.get_string(dgram, index)
    return tags[1:]


def capture(port_sock: socket.socket, n: int, timeout: float = 10.0) -> list[bytes]:
    out = []
    deadline = time.monotonic() + timeout
    port_sock.settimeout(1.0)
    while len(out) < n and time.monotonic() < deadline:
        try:
            out.append(port_sock.recv(65536))
        except TimeoutError:
            continue
    assert len(out) == n, f"got {len(out)} of {n} datagrams"
    return out


@pytest.fixture
def vmc_socket():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    try:
        yield s
    finally:
        s.close()


def check_bundle(dgram: bytes) -> dict:
    """Every rule for one datagram; returns what it carried."""
    from pythonosc.osc_bundle import OscBundle
    from pythonosc.osc_message import OscMessage

    assert OscBundle.dgram_is_bundle(dgram), "each frame is one bundle"
    bundle = OscBundle(dgram)
    assert bundle.timestamp == 0.0 or bundle.timestamp <= 1e-9, "timetag 1 means immediately"
    seq: list[tuple[str, str, list]] = []
    for element in bundle:
        assert isinstance(element, OscMessage), "faced sends no nested bundles"
        seq.append((element.address, osc_typetags(element.dgram), list(element.params)))
    addresses = [a for a, _, _ in seq]
    assert addresses.count("/VMC/Ext/T") == 1, "exactly one /VMC/Ext/T per bundle (EVMC4U)"
    assert addresses.count("/VMC/Ext/Blend/Apply") == 1
    apply_at = addresses.index("/VMC/Ext/Blend/Apply")
    vals = [i for i, a in enumerate(addresses) if a == "/VMC/Ext/Blend/Val"]
    assert vals and max(vals) < apply_at, "Blend/Apply comes after every Blend/Val"
    weights, bones = {}, {}
    for address, tags, args in seq:
        numeric = tags.replace("s", "")
        if address != "/VMC/Ext/OK":
            assert set(numeric) <= {"f"}, f"{address}: type tags {tags!r}: only float32 values"
        if address == "/VMC/Ext/Blend/Val":
            assert tags == "sf"
            assert args[0] not in weights, f"{args[0]} sent twice"
            assert 0.0 <= args[1] <= 1.0
            weights[args[0]] = args[1]
        elif address == "/VMC/Ext/Bone/Pos":
            assert tags == "sfffffff"
            q = args[4:8]
            assert math.isclose(math.sqrt(sum(x * x for x in q)), 1.0, abs_tol=1e-4), q
            bones[args[0]] = args[1:]
        elif address == "/VMC/Ext/T":
            assert tags == "f"
        elif address == "/VMC/Ext/OK":
            assert tags == "i" and args == [1]
    assert "Head" in bones
    t = next(args[0] for a, _, args in seq if a == "/VMC/Ext/T")
    return {"weights": weights, "bones": bones, "t": t, "addresses": addresses}


def test_default_stream_follows_evmc4u_rules(vmc_socket):
    from faced.testing import DaemonProcess

    port = vmc_socket.getsockname()[1]
    extra = "[sources.constant]\nweights = { jawOpen = 0.5, eyeYawLeft = 10.0, eyeYawRight = 10.0 }\n"
    with DaemonProcess(extra=extra, vmc_ports=[port]):
        frames = [check_bundle(d) for d in capture(vmc_socket, 30)]
    for f in frames:
        assert list(f["weights"]) == list(ARKIT_NAMES)
        # Names are unique even case-insensitively (EVMC4U folds case).
        assert len({n.lower() for n in f["weights"]}) == len(f["weights"])
    times = [f["t"] for f in frames]
    assert times == sorted(times) and len(set(times)) == len(times), "one T per frame, increasing"
    assert any(set(f["bones"]) == {"Head", "LeftEye", "RightEye"} for f in frames), "eyes once gaze is known"


def test_pascal_profile_matches_godotxrvmctracker_names(vmc_socket):
    from faced.testing import DaemonProcess

    port = vmc_socket.getsockname()[1]
    # A second vmc sink, as a user adds one for a Godot project next to the default.
    extra = (f'[sinks.godot]\nkind = "vmc"\ntargets = ["127.0.0.1:{port}"]\nprofile = "arkit-pascal"\n'
             "[sources.constant]\nweights = { jawOpen = 0.75 }\n")
    with DaemonProcess(extra=extra, disable=("idle",)):
        frames = [check_bundle(d) for d in capture(vmc_socket, 30)]
    expected = [n[0].upper() + n[1:] for n in ARKIT_NAMES]
    assert list(frames[-1]["weights"]) == expected
    assert frames[-1]["weights"]["JawOpen"] == 0.75
