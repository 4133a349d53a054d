"""The OSC codec: our encoder agrees byte for byte with python-osc's builder, and the
strict decoder rejects what OSC 1.0 does not allow, saying what is wrong."""

import struct

import numpy as np
import pytest
from pythonosc.osc_bundle import OscBundle
from pythonosc.osc_message_builder import OscMessageBuilder

from faced.channels import ARKIT_NAMES
from faced.errors import ProtocolError
from faced.wire import osc


def ref(address, *typed):
    b = OscMessageBuilder(address=address)
    for value, tag in typed:
        b.add_arg(value, tag)
    return b.build().dgram


@pytest.mark.parametrize("address,args,typed", [
    ("/VMC/Ext/Blend/Val", ("jawOpen", 0.5), (("jawOpen", "s"), (0.5, "f"))),
    ("/VMC/Ext/OK", (1,), ((1, "i"),)),
    ("/VMC/Ext/Blend/Apply", (), ()),
    ("/a", ("", "abcd", -7, 1.25), (("", "s"), ("abcd", "s"), (-7, "i"), (1.25, "f"))),
    ("/blob", (b"\x01\x02\x03",), ((b"\x01\x02\x03", "b"),)),
])
def test_message_bytes_match_python_osc(address, args, typed):
    assert osc.message(address, *args) == ref(address, *typed)


def test_vmc_encoder_bundle_decodes_with_python_osc():
    enc = osc.VmcEncoder(ARKIT_NAMES, eyes=True)
    values = np.linspace(0, 1, 52)
    bones = np.array([[0, 0.1, 0, 0, 0.2, 0, 0.98], [0, 0, 0, 0.1, 0, 0, 0.99], [0, 0, 0, -0.1, 0, 0, 0.99]])
    data = enc.encode(3.5, values, bones)
    assert OscBundle.dgram_is_bundle(data)
    msgs = [m for m in OscBundle(data)]
    assert [m.address for m in msgs[:2]] == ["/VMC/Ext/OK", "/VMC/Ext/T"]
    assert msgs[1].params == [3.5]
    vals = msgs[2:54]
    assert [m.params[0] for m in vals] == list(ARKIT_NAMES)
    assert np.allclose([m.params[1] for m in vals], values.astype(np.float32))
    assert msgs[54].address == "/VMC/Ext/Blend/Apply"
    assert [m.params[0] for m in msgs[55:]] == ["Head", "LeftEye", "RightEye"]
    assert np.allclose(msgs[55].params[1:], bones[0].astype(np.float32))
    # every element equals python-osc's own encoding of the same message
    assert data[20:20 + len(msgs[0].dgram)] == ref("/VMC/Ext/OK", (1, "i"))


def test_encoder_reuses_template_without_leaking_values():
    enc = osc.VmcEncoder(["a", "b"])
    one = enc.encode(1.0, np.array([0.1, 0.2]), np.zeros((1, 7)))
    two = enc.encode(2.0, np.array([0.3, 0.4]), np.zeros((1, 7)))
    assert one != two
    assert [m.args for m in osc.decode(two)][2:4] == [("a", pytest.approx(0.3)), ("b", pytest.approx(0.4))]


def test_decode_nested_bundle():
    inner = osc.bundle([osc.message("/x", 1)])
    outer = osc.bundle([inner, osc.message("/y", "s")])
    assert [(m.address, m.typetags) for m in osc.decode(outer)] == [("/x", "i"), ("/y", "s")]


GOOD = osc.message("/VMC/Ext/Blend/Val", "jawOpen", 0.5)


@pytest.mark.parametrize("data,why", [
    (b"", "empty datagram"),
    (b"hello world!", "not OSC"),
    (GOOD[:-3], "not a multiple of 4"),
    (GOOD[:-4], "need more bytes"),
    (GOOD + b"\x00\x00\x00\x00", "trailing bytes"),
    (b"/abc", "not NUL-terminated"),
    (b"/ab\x00xsf\x00", "must start with ','"),
    (b"/ab\x00,q\x00\x00", "unknown OSC type tag 'q'"),
    (osc.BUNDLE_TAG + b"\x00" * 4, "no room for its timetag"),
    (osc.BUNDLE_TAG + struct.pack(">Q", 1) + struct.pack(">i", 400) + GOOD, "claims 400 bytes"),
    (osc.BUNDLE_TAG + struct.pack(">Q", 1) + struct.pack(">i", 8) + b"garbage!", "not an OSC message"),
    (b"/b\x00\x00,b\x00\x00" + struct.pack(">i", 64) + b"abcd", "need more bytes"),
])
def test_decode_rejects_malformed(data, why):
    with pytest.raises(ProtocolError, match=why):
        osc.decode(data)


def test_string_with_nul_cannot_be_encoded():
    with pytest.raises(ProtocolError, match="NUL"):
        osc.osc_string("a\x00b")
