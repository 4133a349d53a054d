"""Headless Chromium for the viewer's tests and benchmark (Python playwright).

Uses the system browser (Debian ``chromium`` at ``/usr/bin/chromium``, or
``FACED_CHROMIUM``) through ``executable_path``: playwright's own browser download is never
used.  WebGL 2 renders through SwiftShader.  playwright is imported only here.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterator
from typing import Any

CHROMIUM_FLAGS = [
    "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--enable-unsafe-swiftshader", "--use-angle=swiftshader",
    "--disable-background-timer-throttling", "--disable-renderer-backgrounding",
]


def chromium_path() -> str | None:
    path = os.environ.get("FACED_CHROMIUM") or shutil.which("chromium") or "/usr/bin/chromium"
    return path if os.path.exists(path) else None


@contextlib.contextmanager
def browser_page(width: int = 1100, height: int = 700) -> Iterator[Any]:
    """A fresh headless Chromium (own --user-data-dir) and one page; closed on exit."""
    from playwright.sync_api import sync_playwright

    exe = chromium_path()
    if exe is None:
        raise RuntimeError("no chromium found (apt-get install chromium, or set FACED_CHROMIUM)")
    profile = tempfile.mkdtemp(prefix="faced-chromium-")
    try:
        with sync_playwright() as pw:
            context = pw.chromium.launch_persistent_context(
                profile, executable_path=exe, headless=True, args=CHROMIUM_FLAGS,
                viewport={"width": width, "height": height})
            try:
                page = context.pages[0] if context.pages else context.new_page()
                yield page
            finally:
                context.close()
    finally:
        shutil.rmtree(profile, ignore_errors=True)


__all__ = ["CHROMIUM_FLAGS", "chromium_path", "browser_page"]
