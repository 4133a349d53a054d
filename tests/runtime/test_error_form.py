"""A bad field of a control command is refused in one form, as the config file's are:
``COMMAND.FIELD: got VALUE; allowed: WHAT`` (lipsync.text answered ``expected (s text ...)``,
rig.switch ``give name ...; got {...}``, an unknown source ``unknown source 'x'; sources: ...``,
constant.set ``weights.jawOpen: ...`` without its command, lipsync.viseme ``lipsync.viseme:
viseme: got ...``)."""

import re
import time

import pytest

from faced.testing import DaemonProcess
from faced.wire import osc

FORM = re.compile(r"^[a-z]+(\.[A-Za-z_]+)+(\[\d+\])?(\.[A-Za-z_]+)*: got .+; allowed: .+$", re.S)

CASES = [
    ("lipsync.text", {"text": 10}, "lipsync.text.text: got 10; allowed: the text about to be spoken"),
    ("lipsync.text", {"text": "1984"}, "lipsync.text.text: got '1984'; allowed: the text about to be spoken"),
    ("lipsync.viseme", {"viseme": "zz"}, "lipsync.viseme.viseme: got 'zz'; allowed: an OVRLipSync viseme"),
    ("lipsync.viseme", {"viseme": "aa", "weight": 2}, "lipsync.viseme.weight: got 2; allowed: a number in 0 .. 1"),
    ("lipsync.weights", {"weights": {"jawOpen": "x"}}, "lipsync.weights.weights.jawOpen: got 'x'; allowed: a finite"),
    ("lipsync.params", {"threshold": 9}, "lipsync.params.threshold: got 9.0; allowed: a number in -1.0 .. 2.0"),
    ("lipsync.energies", {"energies": [1]}, "lipsync.energies.energies: got [1]; allowed: 3 band energies"),
    ("rig.switch", {"name": 5}, "rig.switch.name: got 5; allowed: a rig name, a rig file, 'next' or 'prev'"),
    ("rig.switch", {"name": "nosuchrig"}, "rig.switch.name: got 'nosuchrig'; allowed: "),
    ("rig.hold", {"expression": "grumpy"}, "rig.hold.expression: got 'grumpy'; allowed: one of neutral, happy"),
    ("rig.point", {"x": "a", "y": 0}, "rig.point: got {'x': 'a', 'y': 0}; allowed: two numbers x, y"),
    ("source.enable", {"name": "nope"}, "source.enable.name: got 'nope'; allowed: a configured source: idle, "),
    ("source.set", {"name": "nope", "weight": 0.5}, "source.set.name: got 'nope'; allowed: a configured source: "),
    ("constant.set", {"weights": {"jawOpen": "x"}}, "constant.set.weights.jawOpen: got 'x'; allowed: a number"),
    ("constant.set", {"weights": 3}, "constant.set.weights: got 3; allowed: a map of channel -> value"),
]


@pytest.fixture(scope="module")
def daemon():
    with DaemonProcess(extra='[sources.lipsync]\ninput = "none"\nmethod = "phonemes"\n') as d:
        yield d


@pytest.mark.parametrize("cmd, fields, start", CASES, ids=[f"{c}-{i}" for i, (c, _, _) in enumerate(CASES)])
def test_a_bad_field_is_refused_in_one_form(daemon, cmd, fields, start):
    reply = daemon.ctl(cmd, **fields)
    assert reply["ok"] is False and reply["error"].startswith(start), reply
    assert FORM.match(reply["error"]), reply["error"]


def test_an_osc_source_address_that_is_no_command_is_an_unknown_address(daemon):
    """/faced/source/set ran source 'source''s command 'set': 'unknown source 'source''."""
    daemon.send_osc(osc.message("/faced/source/set", "idle", "weight", 0.5))
    deadline = time.monotonic() + 5
    while "'/faced/source/set'" not in daemon.log() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert "osc_input: unknown address '/faced/source/set' (allowed: /faced/<source>/<command>" in daemon.log()
