"""``name`` picks one of several sources of a kind (protocol/README): with the default
``constant`` source and a second one, ``constant.set name=constant2`` goes to the second,
even though ``constant`` is also the first one's name; a ``name`` that is no source of
that kind (``rig.switch name=chewing``: a rig) stays a field of the command."""

from __future__ import annotations

from faced.testing import DaemonProcess


def test_name_picks_another_source_of_the_kind():
    with DaemonProcess(extra='[sources.constant2]\nkind = "constant"\n', disable=("idle",)) as d:
        reply = d.ctl("constant.set", name="constant2", weights={"jawOpen": 0.7})
        assert reply["ok"] and reply["name"] == "constant2", reply
        assert reply["weights"] == {"jawOpen": 0.7}, reply
        assert d.ctl("constant.set", weights={"jawOpen": 0.2})["name"] == "constant"
        assert d.ctl("constant.set", name="constant", weights={"jawOpen": 0.3})["name"] == "constant"
        assert d.ctl("constant.clear", name="constant2")["name"] == "constant2"
        reply = d.ctl("rig.switch", name="chewing")
        assert reply["ok"] and reply["name"] == "rig" and reply["rig"] == "chewing", reply


def test_a_renamed_rig_source_takes_rig_switch_and_expression_commands_by_name():
    """A rig source of another name (the default 'rig' disabled): ``name`` picks it and the
    rig or expression goes as ``rig`` / ``expression`` (``name`` was both, so rig.switch
    could only reach the disabled default: 'source 'rig' is not running')."""
    with DaemonProcess(extra='[sources.pad]\nkind = "rig"\n[sources.rig]\nenabled = false\n',
                       disable=("idle",)) as d:
        reply = d.ctl("rig.switch", name="pad", rig="chewing")
        assert reply["ok"] and reply["name"] == "pad" and reply["rig"] == "chewing", reply
        reply = d.ctl("rig.expression.add", name="pad", expression="smirk", x=0.3, y=0.2,
                      weights={"mouthSmileLeft": 0.8})
        assert reply["ok"] and reply["name"] == "pad", reply
        assert "smirk" in d.ctl("rig.state", name="pad")["result"]["expressions"], reply
        reply = d.ctl("rig.expression.remove", name="pad", expression="smirk")
        assert reply["ok"] and "smirk" not in d.ctl("rig.state", name="pad")["result"]["expressions"], reply
        # the source's own name still works as before, and a clash is refused with both values
        assert d.ctl("pad.switch", name="emotions")["rig"] == "emotions"
        reply = d.ctl("pad.switch", name="chewing", rig="emotions")
        assert not reply["ok"] and "'chewing'" in reply["error"] and "'emotions'" in reply["error"], reply
        assert d.ctl("rig.state", name="pad")["rig"] == "emotions"
