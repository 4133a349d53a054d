"""Every subcommand's --help says what it does in plain text: a description under the usage
(faced monitor and faced config had none) and no reST marks (faced ctl and faced keys
printed their docstrings' ``literal`` quotes and 'Forms::')."""

import re
import subprocess
import sys

COMMANDS = ["character", "check-config", "config", "ctl", "devices", "export", "fit", "keys", "monitor",
            "process", "record", "run", "view"]


def test_every_subcommand_has_a_plain_description():
    top = subprocess.run([sys.executable, "-m", "faced", "--help"], capture_output=True, text=True, timeout=60)
    assert top.returncode == 0
    listed = [m.group(1) for ln in top.stdout.splitlines() if (m := re.match(r"^ {4}([a-z][a-z-]+)(\s|$)", ln))]
    assert sorted(listed) == sorted(COMMANDS), listed
    for cmd in COMMANDS:
        r = subprocess.run([sys.executable, "-m", "faced", cmd, "--help"], capture_output=True, text=True,
                           timeout=60)
        assert r.returncode == 0 and r.stderr == "", (cmd, r.stderr)
        blocks = r.stdout.split("\n\n")
        assert not blocks[1].lstrip().startswith(("options:", "positional arguments:")), (cmd, r.stdout[:400])
        assert "``" not in r.stdout and "::" not in r.stdout, (cmd, r.stdout)
