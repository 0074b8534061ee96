"""Screenshots of an HTML file in headless Chromium, and a check that its script runs without error.

Uses the flags that render meshcat's WebGL through SwiftShader with no GPU, and keeps
Chromium off the network (no background networking, no component updates, no QUIC).
``--virtual-time-budget`` advances the page's clock, so a meshcat animation can be
photographed at a chosen instant without waiting for it.

:func:`check_page` reads the page's console from Chromium's log (``--enable-logging=stderr``):
an exception nobody caught is logged as ``"Uncaught ..."``. Chromium logs every console level
alike, so the page checked is a copy whose first script makes ``console.error`` also log a
marked line; a page can thus fail with no exception (three.js reports a mesh it cannot merge
with ``console.error`` and draws nothing).
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

from ..errors import VizError

__all__ = ["CHROMIUM_NAMES", "PageReport", "check_page", "find_chromium", "screenshot"]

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


def _run(
    url: str,
    png: Path,
    *,
    virtual_time_ms: int,
    size: tuple[int, int],
    timeout: float,
    chromium: str | None,
    log: bool = False,
) -> tuple[int, str]:
    """Open ``url`` in headless Chromium, let ``virtual_time_ms`` of page time pass, shoot ``png``.

    Returns:
        Chromium's exit code and its standard error (with ``log``, the console's lines too).
    """
    exe = chromium or find_chromium()
    if exe is None:
        raise VizError("no chromium executable found (apt-get install chromium, or set $CHROMIUM)", field="chromium")
    with tempfile.TemporaryDirectory(prefix="cyclic_arm_chromium_") as profile:
        cmd = [
            exe, "--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader",
            "--disable-quic", "--no-first-run", "--disable-background-networking",
            "--disable-component-update", "--disable-sync", "--hide-scrollbars",
            f"--user-data-dir={profile}", f"--window-size={int(size[0])},{int(size[1])}",
            f"--virtual-time-budget={int(virtual_time_ms)}", f"--screenshot={png}",
            *(["--enable-logging=stderr", "--v=0"] if log else []), url,
        ]  # fmt: skip
        proc = subprocess.Popen(
            cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, stdin=subprocess.DEVNULL, start_new_session=True
        )
        try:
            _, err = proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()
            raise VizError(f"chromium did not finish within {timeout:g} s", field="chromium") from None
    return proc.returncode, err.decode("utf-8", "replace") if err else ""


#: Marks a ``console.error`` call in Chromium's log (the log gives every console level as INFO).
CONSOLE_ERROR_MARK = "cyclic_arm:console.error:"

# Runs before the page's own scripts: console.error also logs a marked line.
_HOOK = (
    "<script>(function(){var e=console.error;console.error=function(){"
    "var a=Array.prototype.slice.call(arguments).map(function(x){return x instanceof Error?x.message:String(x)});"
    f'console.log("{CONSOLE_ERROR_MARK} "+a.join(" "));return e.apply(console,arguments)}}}})();</script>'
)

_CONSOLE = re.compile(r':CONSOLE[:(][^\]]*\] "(.*)", source: (.*)$')


@dataclass(frozen=True)
class PageReport:
    """What a page's script said while it ran in headless Chromium.

    Attributes:
        console: every console message, in order.
        uncaught: the exceptions nobody caught (messages starting with ``Uncaught``).
        errors: the ``console.error`` messages.
    """

    console: tuple[str, ...]
    uncaught: tuple[str, ...]
    errors: tuple[str, ...]

    @property
    def ok(self) -> bool:
        """True when the script raised nothing uncaught and logged no error."""
        return not self.uncaught and not self.errors

    def summary(self, limit: int = 3) -> str:
        """One line: "ok", or the first ``limit`` uncaught exceptions and console errors."""
        if self.ok:
            return "ok"
        bad = [*self.uncaught, *self.errors]
        more = f" (+{len(bad) - limit} more)" if len(bad) > limit else ""
        return (
            f"{len(self.uncaught)} uncaught, {len(self.errors)} console errors: "
            + " | ".join(m[:200] for m in bad[:limit])
            + more
        )


def _hooked(html: bytes) -> bytes:
    """``html`` with :data:`_HOOK` as its first script (after ``<head>``, else at the start)."""
    m = re.search(rb"<head[^>]*>", html[:4096], re.IGNORECASE)
    at = m.end() if m else 0
    return html[:at] + _HOOK.encode() + html[at:]


def check_page(
    path: str | Path,
    *,
    virtual_time_ms: int = 3000,
    size: tuple[int, int] = (640, 480),
    timeout: float = 180.0,
    chromium: str | None = None,
) -> PageReport:
    """Run the HTML file ``path`` in headless Chromium and collect its uncaught exceptions and console errors.

    The file is copied to a private directory with a first script that marks ``console.error``
    calls, opened from there (a self-contained page such as :func:`~cyclic_arm.viz.html.export_html`
    writes needs nothing beside it), and given ``virtual_time_ms`` of page time.

    Args:
        path: a local HTML file.
        virtual_time_ms: page time to let pass [ms].
        size: window width and height [px].
        timeout: wall-clock limit of the Chromium process [s].
        chromium: executable; default :func:`find_chromium`.

    Raises:
        VizError: no Chromium, the file cannot be read, or Chromium did not run the page.
    """
    try:
        html = Path(path).read_bytes()
    except OSError as exc:
        raise VizError(f"cannot read page {str(path)!r}: {exc.strerror or exc}", field="path") from None
    with tempfile.TemporaryDirectory(prefix="cyclic_arm_page_") as tmp:
        page = Path(tmp) / "page.html"
        page.write_bytes(_hooked(html))
        png = Path(tmp) / "page.png"
        code, err = _run(
            page.as_uri(), png, virtual_time_ms=virtual_time_ms, size=size, timeout=timeout, chromium=chromium, log=True
        )
        ran = png.is_file() and png.stat().st_size > 0
    if not ran:
        tail = err.strip().splitlines()[-3:]
        raise VizError(f"chromium did not run the page (exit {code}): {' | '.join(tail)}", field="chromium")
    console, uncaught, errors = [], [], []
    for line in err.splitlines():
        m = _CONSOLE.search(line)
        if not m:
            continue
        msg = m.group(1)
        if msg.startswith(CONSOLE_ERROR_MARK):
            errors.append(msg[len(CONSOLE_ERROR_MARK) :].strip())
            continue  # console.error logs the message again, unmarked
        if msg.startswith("Uncaught"):
            uncaught.append(msg)
        console.append(msg)
    return PageReport(console=tuple(console), uncaught=tuple(uncaught), errors=tuple(errors))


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
    src = str(url_or_path)
    url = src if "://" in src else Path(src).resolve().as_uri()
    png = Path(png).resolve()
    png.parent.mkdir(parents=True, exist_ok=True)
    png.unlink(missing_ok=True)
    code, err = _run(url, png, virtual_time_ms=virtual_time_ms, size=size, timeout=timeout, chromium=chromium)
    if not png.is_file() or png.stat().st_size == 0:
        tail = err.strip().splitlines()[-3:]
        raise VizError(f"chromium wrote no screenshot (exit {code}): {' | '.join(tail)}", field="chromium")
    return png
