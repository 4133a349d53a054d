"""``faced ctl help`` names the fields ``rig.hid_report`` takes (it said ``{report}``,
which the command refuses: it reads ``hex``)."""

import re

from faced.testing import DaemonProcess
from support.hid import ds4_usb


def test_the_fields_help_names_are_the_fields_it_takes():
    with DaemonProcess(disable=("idle",)) as d:
        text = d.ctl("help")["commands"]["rig.hid_report"]
        fields = [f.strip().rstrip("?") for f in re.match(r"\{([^}]*)\}", text).group(1).split(",")]
        assert fields == ["hex", "profile", "descriptor"], text
        for p in ("dualshock4", "dualsense", "switch-pro", "xbox-bt", "generic"):
            assert p in text, text
        reply = d.ctl("rig.hid_report", hex=ds4_usb(lx=255).hex(), profile="dualshock4")
        assert reply["ok"] and reply["result"]["accepted"] and reply["result"]["point"][0] > 0.9, reply
