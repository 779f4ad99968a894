"""Headless Chromium for measuring the page (the bench, the tests): Debian's ``chromium`` through Playwright.

Playwright's own browser download is not used: the browser is the system's (``apt-get install chromium``), given
to Playwright as ``executable_path``. WebGL2 without a GPU runs on ANGLE over SwiftShader (software Vulkan).
"""
from __future__ import annotations

import shutil

from ..errors import EnvlightsError

#: How to get what the page measurements need.
INSTALL_CHROMIUM = ("needs Debian's chromium and Playwright for Python: apt-get install chromium; "
                    "pip install playwright (make setup does both where it can)")
#: The WebGL back-ends of :func:`chromium_args`.
ANGLE_BACKENDS = ("gl-egl", "swiftshader")
_COMMON = ("--no-sandbox", "--use-gl=angle", "--ignore-gpu-blocklist", "--disable-gpu-sandbox",
           "--disable-dev-shm-usage", "--disable-background-timer-throttling", "--disable-renderer-backgrounding",
           "--disable-backgrounding-occluded-windows")


def chromium_args(angle: str = "gl-egl") -> list:
    """Chromium's arguments for headless WebGL2 on ``angle`` (:data:`ANGLE_BACKENDS`); ``--no-sandbox`` for root."""
    if angle not in ANGLE_BACKENDS:
        raise EnvlightsError(f"--angle {angle}: expected one of {', '.join(ANGLE_BACKENDS)}")
    extra = ("--use-angle=swiftshader", "--enable-unsafe-swiftshader") if angle == "swiftshader" else \
        ("--use-angle=gl-egl",)
    return [*_COMMON, *extra]


#: The default arguments (ANGLE on gl-egl).
CHROMIUM_ARGS = tuple(chromium_args())


def find_chromium() -> str:
    """The path of the system's Chromium, or :class:`EnvlightsError` with the install line."""
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        raise EnvlightsError(f"chromium: not found; the page measurement {INSTALL_CHROMIUM}")
    try:
        import playwright  # noqa: F401
    except ImportError:
        raise EnvlightsError(f"playwright: not installed; the page measurement {INSTALL_CHROMIUM}") from None
    return exe


#: A script for Playwright's ``page.evaluate``: resolves once the page's script has set up or failed (the page's
#: ``envlights-ready`` event; no polling, and no ``eval`` in the page, which its Content-Security-Policy forbids
#: and ``page.wait_for_function`` may need).
WHEN_READY = ("() => new Promise((resolve) => { const e = window.envlights; "
              "if (e && (e.ready || e.status === 'error')) resolve(); "
              "else window.addEventListener('envlights-ready', () => resolve(), {once: true}); })")
