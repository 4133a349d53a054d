"""``faced ctl help`` names the fields ``rig.hid_report`` takes (it said ``{report}``,
which the command refuses: it reads ``hex``)."""

import re

import pytest

from faced import config
from faced.errors import ConfigErrors
from faced.testing import DaemonProcess
from faced.wire import osc
from support.hid import ds4_usb
from support.wait import until


def test_the_fields_help_names_are_the_fields_it_takes():
    with DaemonProcess(disable=("idle",)) as d:
        text = d.ctl("help")["commands"]["rig.hid_report"]
        fields = [f.strip().rstrip("?") for f in re.match(r"\{([^}]*)\}", text).group(1).split(",")]
        assert fields == ["hex", "profile", "descriptor"], text
        for p in ("dualshock4", "dualsense", "switch-pro", "xbox-bt", "generic"):
            assert p in text, text
        reply = d.ctl("rig.hid_report", hex=ds4_usb(lx=255).hex(), profile="dualshock4")
        assert reply["ok"] and reply["result"]["accepted"] and reply["result"]["point"][0] > 0.9, reply


def test_rig_commands_refuse_fields_they_do_not_take():
    """``rig.hold on=true`` (what help said) released the hold without a word."""
    with DaemonProcess(disable=("idle",)) as d:
        assert d.ctl("rig.hold", expression="happy")["result"]["hold"] is not None
        reply = d.ctl("rig.hold", on=True)
        assert reply == {"ok": False, "error": "rig.hold: unknown field(s) ['on']; allowed: expression"}, reply
        assert d.ctl("rig.state")["result"]["hold"] is not None          # still held
        reply = d.ctl("rig.switch", rgi="chewing")
        assert reply == {"ok": False, "error": "rig.switch: unknown field(s) ['rgi']; allowed: name, rig"}, reply
        assert d.ctl("rig.neutral", now=1)["error"] == "rig.neutral: unknown field(s) ['now']; allowed: none"
        # 'name' picking the source itself (protocol/README: every source command takes it) is no unknown field
        assert d.ctl("rig.hold", name="rig", expression="")["ok"]
        reply = d.ctl("rig.point", name="rig", x=0.3, y=0.2)
        assert reply["ok"] and reply["point"] == [0.3, 0.2], reply
        assert d.ctl("rig.state", name="rig")["ok"]
        assert d.ctl("rig.state", name="face")["error"] == "rig.state: unknown field(s) ['name']; allowed: none"
        # OSC's argument list is still taken by every command
        d.send_osc(osc.message("/faced/rig/switch", "chewing"))
        assert until(lambda: d.ctl("rig.state")["result"]["rig"] == "chewing", 5.0), d.log()[-2000:]
        assert d.ctl("status")["status"]["counters"]["osc_input"].get("control_errors", 0) == 0


def test_a_descriptor_that_is_not_hex_is_named():
    with DaemonProcess(disable=("idle",)) as d:
        reply = d.ctl("rig.hid_report", hex="0180808080", profile="generic", descriptor="zz")
        assert not reply["ok"] and reply["error"].startswith("rig.hid_report: descriptor 'zz': "), reply
        assert reply["error"].endswith("allowed: the report descriptor's bytes in hex"), reply


def test_a_button_bound_to_a_mistyped_rig_command_is_a_config_problem():
    # it loaded, and the button only logged 'failed' each time it was pressed
    for action, path, allowed in [
        ({"cmd": "rig.swtich", "name": "next"}, "sources.rig.buttons.r1.cmd", "a rig command: rig.point, "),
        ({"cmd": "rig.hold", "expresion": "happy"}, "sources.rig.buttons.r1.expresion",
         "a field of rig.hold: expression"),
    ]:
        with pytest.raises(ConfigErrors) as ei:
            config.load(user={"sources": {"rig": {"buttons": {"r1": action}}}})
        (err,) = ei.value.errors
        assert err.path == path and err.allowed.startswith(allowed), str(err)
    config.load(user={"sources": {"rig": {"buttons": {"r1": {"cmd": "source.disable", "name": "idle"}}}}})
