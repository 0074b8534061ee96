"""The viewing flags of ``cyclic-arm run`` and ``cyclic-arm demo``, and what they do.

``--viz [--speed X] [--no-wait]`` plays the run live in a browser (loopback server);
``--html FILE [--show-cycles 1,10,40]`` writes a self-contained animated HTML file;
``--plots DIR`` writes the convergence and last-cycle figures. The CLI only wires these:
:func:`add_view_arguments` declares them, :meth:`ViewOptions.from_args` checks them
before the run, and :meth:`ViewOptions.render` acts on the Results after it.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..checks import positive_number
from ..errors import ConfigError
from ..viz.clips import default_cycles, parse_show_cycles
from ..viz.server import loopback_zmq_url
from .paths import OUTPUT_FLAGS, check_output_path

if TYPE_CHECKING:
    from ..results import Results
    from ..scenario import Scenario

__all__ = ["ViewOptions", "add_view_arguments", "scene_options"]


def add_view_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--viz``, ``--speed``, ``--no-wait``, ``--html``, ``--show-cycles``, ``--plots``."""
    g = parser.add_argument_group("viewing")
    g.add_argument("--viz", action="store_true", help="play the run live in a browser (meshcat on 127.0.0.1)")
    g.add_argument("--speed", type=float, default=1.0, help="live playback speed (2 = twice real time)")
    g.add_argument("--no-wait", action="store_true",
                   help="with --viz: play at once and exit, without waiting for a browser or Ctrl-C")
    g.add_argument("--viz-server", metavar="ZMQ_URL",
                   help="with --viz: use a running loopback server (python -m cyclic_arm.viz.server) "
                        "instead of starting one, e.g. tcp://127.0.0.1:6000")
    g.add_argument("--html", metavar="FILE", help="write a self-contained animated HTML file of the run")
    g.add_argument("--show-cycles", metavar="LIST", help="cycles to show, e.g. 1,10,40 (default: first and last)")
    g.add_argument("--plots", metavar="DIR", help="write convergence and last-cycle PNGs into DIR")


def _ranges(cycles: tuple[int, ...]) -> str:
    """``(1, 2, 3, 10)`` -> ``"1-3, 10"``."""
    parts, start = [], None
    for i, h in enumerate(cycles):
        start = h if start is None else start
        if i + 1 == len(cycles) or cycles[i + 1] != h + 1:
            parts.append(str(h) if start == h else f"{start}-{h}")
            start = None
    return ", ".join(parts)


@dataclass(frozen=True)
class ViewOptions:
    """Validated viewing options.

    Attributes:
        viz: play live. speed: live playback speed [1]. wait: wait for a browser and Ctrl-C.
        html: HTML file to write, or None. plots: directory for PNGs, or None.
        show_cycles: cycles to show (None: the first and the last).
        viz_server: ZeroMQ URL of a running loopback meshcat server to use, or None.
    """

    viz: bool = False
    speed: float = 1.0
    wait: bool = True
    html: Path | None = None
    plots: Path | None = None
    show_cycles: tuple[int, ...] | None = None
    viz_server: str | None = None

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> ViewOptions:
        """Check the flags (before any simulation); raises ConfigError naming the flag."""
        speed = positive_number(float(getattr(args, "speed", 1.0)), "--speed")
        shows = getattr(args, "show_cycles", None)
        html = getattr(args, "html", None)
        plots = getattr(args, "plots", None)
        for flag, path in (("html", html), ("plots", plots)):
            if path is not None:
                check_output_path(path, f"--{flag}", directory=OUTPUT_FLAGS[flag])
        viz = bool(getattr(args, "viz", False))
        if shows is not None and not (viz or html):
            raise ConfigError("only applies with --viz or --html", field="--show-cycles")
        viz_server = getattr(args, "viz_server", None)
        if viz_server is not None:
            if not viz:
                raise ConfigError("only applies with --viz", field="--viz-server")
            viz_server = loopback_zmq_url(viz_server)
        return cls(
            viz=viz,
            speed=speed,
            wait=not getattr(args, "no_wait", False),
            html=None if html is None else Path(html),
            plots=None if plots is None else Path(plots),
            show_cycles=None if shows is None else parse_show_cycles(shows),
            viz_server=viz_server,
        )

    @property
    def active(self) -> bool:
        """Whether any output was asked for."""
        return self.viz or self.html is not None or self.plots is not None

    @property
    def needs_trajectory(self) -> bool:
        """Whether the run must record its trajectory."""
        return self.active

    def check_cycles(self, planned: int) -> None:
        """Refuse ``--show-cycles`` beyond the ``planned`` number of cycles."""
        if self.show_cycles is not None and max(self.show_cycles) > planned:
            raise ConfigError(f"cycle {max(self.show_cycles)} is beyond the {planned} cycles of the run",
                              field="--show-cycles")

    def cycles_for(self, completed: int) -> tuple[int, ...]:
        """The cycles to show among ``completed`` ones (a stopped run drops the missing)."""
        if self.show_cycles is None:
            return default_cycles(completed)
        kept = tuple(h for h in self.show_cycles if h <= completed)
        if len(kept) < len(self.show_cycles):
            sys.stderr.write(f"note: the run completed {completed} cycles; showing {kept or (completed,)}\n")
        return kept or (completed,)

    def render(self, res: Results, scenario: Scenario, *, out=None) -> None:
        """Write the plots and the HTML, then play live, for a finished run of ``scenario``."""
        if out is None:
            def out(line: str) -> None:
                print(line, flush=True)

        if not self.active or res.cycles == 0:
            return
        if self.plots is not None:
            from ..plots.run import write_run_plots

            paths = write_run_plots(res, self.plots)
            out(f"wrote {len(paths)} plots into {self.plots}")
        if self.html is None and not self.viz:
            return
        from ..scenario import load_scenario_robot

        robot = load_scenario_robot(scenario.robot)
        cycles = self.cycles_for(res.cycles)
        scene = scene_options(scenario, res)
        if self.html is not None:
            from ..viz.html import export_html

            path = export_html(robot, res, self.html, cycles=cycles, **scene)
            out(f"wrote {path} ({path.stat().st_size / 1e6:.2f} MB, cycles {_ranges(cycles)})")
        if self.viz:
            from ..viz.live import play_live
            from ..viz.server import LiveServer

            server = None if self.viz_server is None else LiveServer.connect(self.viz_server)
            play_live(robot, res, cycles=cycles, speed=self.speed, wait=self.wait, out=out, server=server, **scene)


def scene_options(scenario: Scenario, res: Results) -> dict[str, Any]:
    """The keyword options of both viewers for a run of ``scenario``: frames and overlay.

    The markers and the force arrow go on the frame the cycle is about: the constrained
    frame with a ``[constraint]``, the placed frame of a task-space cycle, else the
    viewers' default (the last frame). ``[viz] frames`` chooses the traced frames. With a
    ``[constraint]``, the overlay draws its surface and, when the run recorded the normal
    force χ (a hybrid trajectory's ``chi`` [N]), the arrow at the constrained frame.
    """
    opts: dict[str, Any] = {}
    spec = scenario.constraint
    if spec is not None:
        opts["ee_frame"] = spec.frame
    elif scenario.task is not None:
        opts["ee_frame"] = scenario.task.frame
    if scenario.viz is not None and scenario.viz.frames is not None:
        opts["trace_frames"] = list(scenario.viz.frames)
    if spec is not None:
        import numpy as np

        from ..viz.overlay import overlay_for

        chi = getattr(res.trajectory, "chi", None)
        force = None if chi is None else np.asarray(chi, float)
        if force is not None and spec.kind != "line":
            force = force[:, 0]  # one surface, one normal component
        opts["overlay"] = overlay_for(spec.kind, spec.geometry, force)
    return opts
