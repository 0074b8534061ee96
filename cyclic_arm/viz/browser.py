"""Screenshots of an HTML file in headless Chromium (for tests and the README images).

Uses the flags that render meshcat's WebGL through SwiftShader with no GPU, and keeps
Chromium off the network (no background networking, no component updates, no QUIC).
``--virtual-time-budget`` advances the page's clock, so a meshcat animation can be
photographed at a chosen instant without waiting for it.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from pathlib import Path

from ..errors import VizError

__all__ = ["CHROMIUM_NAMES", "find_chromium", "screenshot"]

#: Executable names tried, in order (Debian's package installs ``chromium``).
CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")


def find_chromium() -> str | None:
    """Path of a Chromium executable (``$CHROMIUM`` first), or None."""
    env = os.environ.get("CHROMIUM")
    if env and shutil.which(env):
        return shutil.which(env)
    for name in CHROMIUM_NAMES:
        path = shutil.which(name)
        if path:
            return path
    return None


def screenshot(
    url_or_path: str | Path,
    png: str | Path,
    *,
    virtual_time_ms: int = 3000,
    size: tuple[int, int] = (1024, 768),
    timeout: float = 120.0,
    chromium: str | None = None,
) -> Path:
    """Render ``url_or_path`` in headless Chromium and save a PNG screenshot.

    Args:
        url_or_path: an ``http://`` URL or a local HTML file (opened as ``file://``).
        png: output file.
        virtual_time_ms: page time to let pass before the shot [ms].
        size: window width and height [px].
        timeout: wall-clock limit of the Chromium process [s].
        chromium: executable; default :func:`find_chromium`.

    Raises:
        VizError: no Chromium, or it wrote no screenshot.
    """
    exe = chromium or find_chromium()
    if exe is None:
        raise VizError("no chromium executable found (apt-get install chromium, or set $CHROMIUM)", field="chromium")
    src = str(url_or_path)
    url = src if "://" in src else Path(src).resolve().as_uri()
    png = Path(png).resolve()
    png.parent.mkdir(parents=True, exist_ok=True)
    png.unlink(missing_ok=True)
    with tempfile.TemporaryDirectory(prefix="cyclic_arm_chromium_") as profile:
        cmd = [
            exe, "--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader",
            "--disable-quic", "--no-first-run", "--disable-background-networking",
            "--disable-component-update", "--disable-sync", "--hide-scrollbars",
            f"--user-data-dir={profile}", f"--window-size={int(size[0])},{int(size[1])}",
            f"--virtual-time-budget={int(virtual_time_ms)}", f"--screenshot={png}", url,
        ]
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, stdin=subprocess.DEVNULL,
                                start_new_session=True)
        try:
            _, err = proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()
            raise VizError(f"chromium did not finish within {timeout:g} s", field="chromium") from None
    if not png.is_file() or png.stat().st_size == 0:
        tail = err.decode("utf-8", "replace").strip().splitlines()[-3:] if err else []
        raise VizError(f"chromium wrote no screenshot (exit {proc.returncode}): {' | '.join(tail)}", field="chromium")
    return png
