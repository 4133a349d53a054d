"""The suite's policy (tests/conftest.py): a missing tool FAILS a test that needs it,
and only FACED_TEST_ALLOW_MISSING turns that into a skip.  Checked by running pytest on
a small suite that uses our conftest, with oscdump and blender taken off PATH."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

CONFTEST = Path(__file__).with_name("conftest.py")
SUITE = '''
import pytest

@pytest.mark.requires("oscdump")
def test_marker():
    pass

def test_fixture(require_tool):
    require_tool("blender")
'''


def run_suite(tmp_path: Path, allow: str | None) -> subprocess.CompletedProcess:
    shutil.copy(CONFTEST, tmp_path / "conftest.py")
    (tmp_path / "test_needs_tools.py").write_text(SUITE)
    (tmp_path / "bin").mkdir(exist_ok=True)                      # a PATH without the tools
    env = {k: v for k, v in os.environ.items() if k != "FACED_TEST_ALLOW_MISSING"}
    env["PATH"] = str(tmp_path / "bin")
    # tests/ on the path (tests/support), as pyproject's pytest `pythonpath` puts it
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(CONFTEST.parent), env.get("PYTHONPATH")) if p)
    if allow is not None:
        env["FACED_TEST_ALLOW_MISSING"] = allow
    return subprocess.run([sys.executable, "-m", "pytest", "-q", "-rA", "-p", "no:cacheprovider", str(tmp_path)],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)


def test_a_missing_tool_fails_the_run(tmp_path):
    proc = run_suite(tmp_path, None)
    assert proc.returncode != 0, proc.stdout
    assert "oscdump is missing: install Debian liblo-tools" in proc.stdout, proc.stdout
    assert "blender is missing" in proc.stdout and "FACED_TEST_ALLOW_MISSING=blender" in proc.stdout
    assert "skipped" not in proc.stdout.splitlines()[-1]


@pytest.mark.parametrize("allow,skipped,failed", [("oscdump,blender", 2, 0), ("all", 2, 0), ("oscdump", 1, 1)])
def test_only_the_named_tools_may_be_missing(tmp_path, allow, skipped, failed):
    proc = run_suite(tmp_path, allow)
    last = proc.stdout.strip().splitlines()[-1]
    assert f"{skipped} skipped" in last, proc.stdout
    assert (f"{failed} failed" in last) if failed else ("failed" not in last and proc.returncode == 0), proc.stdout
