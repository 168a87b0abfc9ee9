"""Headless Chromium for the editor's browser tests, benchmark and figures (Playwright).

Playwright's own browser download is not used: it drives the system's Chromium
(Debian: ``apt-get install chromium``), found at LASHGEN_CHROMIUM, /usr/bin/chromium or
on PATH. WebGL runs on SwiftShader (software), so no GPU is needed.
"""

import os
import shutil

CHROMIUM_ARGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync",
                 # WebGL on the CPU (SwiftShader): the 3D view needs a WebGL context
                 "--enable-unsafe-swiftshader", "--use-angle=swiftshader")


def chromium_path():
    """Path of the system Chromium, or None."""
    for p in (os.environ.get("LASHGEN_CHROMIUM"), "/usr/bin/chromium", shutil.which("chromium"),
              shutil.which("chromium-browser")):
        if p and os.path.isfile(p) and os.access(p, os.X_OK):
            return p
    return None


def launch(playwright):
    """A headless Chromium browser from a ``sync_playwright()`` context."""
    path = chromium_path()
    if path is None:
        raise RuntimeError("no Chromium found: apt-get install chromium (or set LASHGEN_CHROMIUM)")
    return playwright.chromium.launch(executable_path=path, args=list(CHROMIUM_ARGS))
