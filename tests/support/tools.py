"""The suite's tool policy (see tests/conftest.py): ``require_tool(name)`` returns a
tool's path, fails the test when it is missing, and skips only when
``FACED_TEST_ALLOW_MISSING`` names it; the ``requires`` marker does the same for a whole
test.  Every external program or optional package a test needs is listed in ``TOOLS``
with how to install it."""

from __future__ import annotations

import importlib.util
import os
import shutil
from collections.abc import Callable

import pytest

__all__ = ["ALLOW_ENV", "TOOLS", "allowed_missing", "require_tool"]

ALLOW_ENV = "FACED_TEST_ALLOW_MISSING"


def _chromium() -> str | None:
    from faced.viewer.headless import chromium_path

    return chromium_path()


def _module(name: str) -> Callable[[], str | None]:
    def probe() -> str | None:
        spec = importlib.util.find_spec(name)
        return spec.origin if spec is not None else None
    return probe


def _program(name: str) -> Callable[[], str | None]:
    return lambda: shutil.which(name)


#: tool name -> (probe returning its path or None, how to install it)
TOOLS: dict[str, tuple[Callable[[], str | None], str]] = {
    "chromium": (_chromium, "Debian chromium (requirements/apt/viewer.txt) or FACED_CHROMIUM=/path"),
    "blender": (_program("blender"), "Debian blender (requirements/apt/viewer.txt)"),
    "systemd-analyze": (_program("systemd-analyze"), "Debian systemd (requirements/apt/core.txt)"),
    "oscdump": (_program("oscdump"), "Debian liblo-tools (requirements/apt/core.txt)"),
    "oscsend": (_program("oscsend"), "Debian liblo-tools (requirements/apt/core.txt)"),
    "espeak-ng": (_program("espeak-ng"), "Debian espeak-ng (requirements/apt/lipsync.txt)"),
    "sox": (_program("sox"), "Debian sox (requirements/apt/lipsync.txt)"),
    "pulseaudio": (_program("pulseaudio"), "Debian pulseaudio (requirements/apt/lipsync.txt)"),
    "pactl": (_program("pactl"), "Debian pulseaudio-utils (requirements/apt/lipsync.txt)"),
    "paplay": (_program("paplay"), "Debian pulseaudio-utils (requirements/apt/lipsync.txt)"),
    "godot3-server": (_program("godot3-server"), "Debian godot3-server (requirements/apt/engines.txt)"),
    "mcs": (_program("mcs"), "Debian mono-mcs (requirements/apt/engines.txt)"),
    "mono": (_program("mono"), "Debian mono-mcs (requirements/apt/engines.txt)"),
    "hidtools": (_module("hidtools"), "pip hid-tools (requirements/nodeps-rig.txt, installed --no-deps)"),
    "mediapipe": (_module("mediapipe"), "pip mediapipe (requirements/nodeps-capture.txt, installed --no-deps)"),
}


def allowed_missing() -> set[str]:
    """The tool names ``FACED_TEST_ALLOW_MISSING`` lets the suite skip."""
    return {t.strip() for t in os.environ.get(ALLOW_ENV, "").split(",") if t.strip()}


def require_tool(name: str) -> str:
    """The path of tool ``name``; fails the test when it is missing, unless the opt-out
    variable names it (then the test is skipped)."""
    if name not in TOOLS:
        raise ValueError(f"unknown tool {name!r}; known: {', '.join(sorted(TOOLS))}")
    probe, install = TOOLS[name]
    path = probe()
    if path:
        return path
    allowed = allowed_missing()
    if name in allowed or "all" in allowed:
        pytest.skip(f"{name} is missing and {ALLOW_ENV} allows it")
    pytest.fail(f"{name} is missing: install {install} (`make test` does), or set "
                f"{ALLOW_ENV}={name} to skip the tests that need it", pytrace=False)


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "requires(*tools): the test needs these tools (tests/conftest.py)")


def pytest_runtest_setup(item: pytest.Item) -> None:
    for mark in item.iter_markers("requires"):
        for name in mark.args:
            require_tool(name)


@pytest.fixture(name="require_tool", scope="session")
def require_tool_fixture() -> Callable[[str], str]:
    """``require_tool(name)`` inside a test: the tool's path, or fail (skip if opted out)."""
    return require_tool
