"""Headless Chromium for the studio's browser tests, figures and screenshots.

Playwright for Python drives Debian's ``chromium`` (``apt-get install chromium``; ``make browser``
installs it where missing) — never a browser Playwright would download. Each launch gets a fresh
profile in a temporary folder and the flags that keep Chromium off the network
(:data:`CHROMIUM_ARGS`).
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterator
from typing import Any

__all__ = ["CHROMIUM_ARGS", "CHROMIUM_ENV", "browser_unavailable", "chromium_path", "headless"]

CHROMIUM_ENV = "DORAHAND_CHROMIUM"
"""Environment variable naming the Chromium executable (default: ``chromium`` on the PATH)."""

CHROMIUM_ARGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
)
"""Flags for a headless run as root in a container, with no traffic of the browser's own."""


def chromium_path() -> str | None:
    """The Chromium executable, or None where there is none."""
    named = os.environ.get(CHROMIUM_ENV)
    if named:
        return named if os.access(named, os.X_OK) else None
    for candidate in ("chromium", "chromium-browser"):
        found = shutil.which(candidate)
        if found:
            return found
    return "/usr/bin/chromium" if os.access("/usr/bin/chromium", os.X_OK) else None


def browser_unavailable() -> str | None:
    """Why no headless browser can run here (None when it can)."""
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return "Playwright for Python is not installed (the studio extra)"
    if chromium_path() is None:
        return "no chromium executable (make browser installs Debian's)"
    return None


@contextlib.contextmanager
def headless(viewport: tuple[int, int] = (1400, 1000)) -> Iterator[Any]:
    """A Playwright browser context on headless Chromium with a fresh profile (yields it)."""
    from playwright.sync_api import sync_playwright

    exe = chromium_path()
    if exe is None:
        raise RuntimeError("no chromium executable (make browser installs Debian's)")
    profile = tempfile.mkdtemp(prefix="studio-chromium-")
    try:
        with sync_playwright() as pw:
            context = pw.chromium.launch_persistent_context(
                profile,
                executable_path=exe,
                headless=True,
                args=list(CHROMIUM_ARGS),
                viewport={"width": viewport[0], "height": viewport[1]},
            )
            try:
                yield context
            finally:
                context.close()
    finally:
        shutil.rmtree(profile, ignore_errors=True)
