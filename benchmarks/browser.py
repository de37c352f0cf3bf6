"""A report page rendered in headless Chromium (Debian's ``chromium`` package): its DOM after
rendering, its console's errors and a screenshot. Used by ``tests/test_report_browser.py``
and ``examples/real_rig_reports.py``."""

from __future__ import annotations

import re
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

#: The browsers tried, in order.
BROWSERS = ("chromium", "chromium-browser", "google-chrome")
_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
          "--no-first-run", "--disable-extensions", "--allow-file-access-from-files")


@dataclass(frozen=True)
class Rendered:
    """What the browser made of a page."""

    dom: str
    console_errors: tuple[str, ...]
    screenshot: Path


def browser() -> str | None:
    """The path of a Chromium on this machine, or None."""
    return next((p for p in map(shutil.which, BROWSERS) if p), None)


def render(page: Path, screenshot: Path, width: int = 1280, height: int = 2400,
           timeout: float = 60.0) -> Rendered:
    """``page`` rendered: the DOM (``--dump-dom``), the console's error lines (the
    renderer's log, ``--enable-logging=stderr``) and a PNG of the first ``height`` pixels.
    """
    exe = browser()
    if exe is None:
        raise RuntimeError(f"no browser: none of {', '.join(BROWSERS)} is on PATH")
    url = page.resolve().as_uri()
    with tempfile.TemporaryDirectory() as profile:
        common = [exe, *_FLAGS, f"--user-data-dir={profile}", f"--window-size={width},{height}"]
        dom = subprocess.run([*common, "--enable-logging=stderr", "--v=0", "--dump-dom", url],
                             capture_output=True, text=True, timeout=timeout, check=True)
        subprocess.run([*common, f"--screenshot={screenshot}", url], capture_output=True,
                       text=True, timeout=timeout, check=True)
    errors = tuple(line for line in dom.stderr.splitlines()
                   if re.search(r"CONSOLE|Uncaught|Failed to load resource", line)
                   and re.search(r"error|Uncaught|Failed", line, re.IGNORECASE))
    return Rendered(dom.stdout, errors, screenshot)
