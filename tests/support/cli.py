"""The faced command line as the tests run it: ``faced_cli(*args)`` is ``python -m faced ARGS``
in a child process, its output captured as text (the faced under test: the interpreter and
sys.path of the test run)."""

from __future__ import annotations

import subprocess
import sys

__all__ = ["faced_cli"]


def faced_cli(*args: str, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "faced", *args], capture_output=True, text=True, timeout=timeout)
