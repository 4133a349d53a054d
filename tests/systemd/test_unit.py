"""The unit file passes systemd-analyze verify and scores well on its security check."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
UNIT = ROOT / "systemd" / "faced.service"

pytestmark = pytest.mark.requires("systemd-analyze")   # fails when missing (tests/conftest.py)


def _unit_with_real_binary(tmp_path: Path) -> Path:
    """The shipped unit with ExecStart pointing at this checkout's faced (verify checks it exists)."""
    faced = Path(sys.executable).with_name("faced")
    assert faced.exists(), "faced must be installed in the venv"
    text = UNIT.read_text().replace("ExecStart=/usr/local/bin/faced", f"ExecStart={faced}")
    out = tmp_path / "faced.service"
    out.write_text(text)
    return out


def test_verify_has_empty_stderr(tmp_path):
    unit = _unit_with_real_binary(tmp_path)
    r = subprocess.run(["systemd-analyze", "verify", str(unit)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stderr.strip() == ""


def test_security_exposure_is_low(tmp_path):
    unit = _unit_with_real_binary(tmp_path)
    r = subprocess.run(["systemd-analyze", "security", "--offline=true", str(unit)],
                       capture_output=True, text=True, timeout=60)
    m = re.search(r"Overall exposure level for \S+: ([0-9.]+)", r.stdout + r.stderr)
    assert m, r.stdout + r.stderr
    score = float(m.group(1))
    (ROOT / "artifacts").mkdir(exist_ok=True)
    (ROOT / "artifacts" / "systemd-security.txt").write_text(r.stdout)
    assert score <= 2.0, f"exposure {score}"


def test_unit_has_the_service_contract():
    text = UNIT.read_text()
    for line in ("Type=notify", "Restart=on-failure", "WatchdogSec=", "User=faced", "ProtectSystem=strict",
                 "PrivateTmp=yes", "NoNewPrivileges=yes", "DeviceAllow=char-video4linux rw",
                 "DeviceAllow=char-hidraw rw", "ExecReload=/bin/kill -HUP $MAINPID"):
        assert line in text, line
