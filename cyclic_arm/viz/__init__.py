"""See the cycles: meshcat scenes of a run, live (loopback server) or as standalone HTML.

    clips      which cycles to show, resampled frames (pure numpy)
    overlay    optional constraint surface and normal-force arrow (plain data)
    scene      CycleScene: arm meshes, equilibrium points, traces, camera
    recorder   SceneRecorder: an in-process meshcat window that writes static HTML
    html       export_html: the animated, self-contained HTML file; show: the same inline in a notebook
    server     LiveServer: meshcat's bridge bound to 127.0.0.1, as a child process
    live       play_live: real-time playback in the browser
    browser    headless-Chromium screenshots (tests, README images)

The CLI's viewing flags (--viz, --html, --plots, …) are in :mod:`cyclic_arm.cli.view`.

Everything here reads Results (and the robot for meshes and kinematics); nothing
reaches into the simulator.
"""

from __future__ import annotations

import importlib
from typing import Any

#: public name -> submodule; loaded on first use, so that importing ``cyclic_arm.viz`` (the CLI does)
#: does not pull in meshcat.
_EXPORTS = {
    "AnimatedScene": "html",
    "ConstraintOverlay": "overlay",
    "CycleClip": "clips",
    "CycleScene": "scene",
    "LiveServer": "server",
    "SceneRecorder": "recorder",
    "animated_scene": "html",
    "camera_offset": "scene",
    "InlineScene": "html",
    "find_chromium": "browser",
    "screenshot": "browser",
    "cycle_clips": "clips",
    "default_cycles": "clips",
    "export_html": "html",
    "parse_show_cycles": "clips",
    "play_clips": "live",
    "play_live": "live",
    "show": "html",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        return getattr(importlib.import_module(f".{_EXPORTS[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return __all__
