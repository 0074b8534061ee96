"""The handlers of ``cyclic-arm run | demo | paper | robots | laws | native``.

Each takes the parsed arguments and returns an exit code (:mod:`.codes`).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from ..errors import NativeBuildError
from ..results import Results
from .codes import EXIT_DIVERGED, EXIT_NO_NATIVE, EXIT_OK, EXIT_SIGINT, bad_input
from .view import ViewOptions

__all__ = ["cmd_demo", "cmd_laws", "cmd_native", "cmd_paper", "cmd_robots", "cmd_run", "format_table", "report"]


class _Progress:
    """A progress bar on stderr, shown once a run has lasted more than a second."""

    def __init__(self, label: str) -> None:
        self.label = label
        self.t0 = time.perf_counter()
        self.shown = False
        self.tty = sys.stderr.isatty()

    def __call__(self, done: int, total: int) -> None:
        if time.perf_counter() - self.t0 < 1.0:
            return
        self.shown = True
        width = 30
        fill = int(width * done / total)
        end = "\n" if done == total or not self.tty else ""
        if self.tty or done == total or done % max(1, total // 10) == 0:
            lead = "\r" if self.tty else ""
            sys.stderr.write(f"{lead}{self.label} [{'#' * fill}{'.' * (width - fill)}] {done}/{total} cycles{end}")
            sys.stderr.flush()

    def close(self) -> None:
        if self.shown and self.tty:
            sys.stderr.write("\n")


def format_table(res: Results) -> str:
    """Per-cycle table of the max error over points, one column per slow-state block.

    When the measurement is imperfect (sensor faults), a last column gives the error of the
    true joint positions.
    """
    cols = [res.max_errors()]
    names = list(res.blocks)
    if res.true_position is not None and res.cycles and not np.allclose(
        res.true_position, res.errors[res.blocks[0]], rtol=0, atol=1e-15
    ):
        cols.append(res.true_position.max(axis=1)[:, None])
        names.append("true position")
    head = f"{'cycle':>5}  " + "  ".join(f"{b:>13}" for b in names)
    rows = [head, "-" * len(head)]
    for h, row in enumerate(np.hstack(cols)):
        rows.append(f"{h + 1:>5}  " + "  ".join(f"{x:>13.3e}" for x in row))
    return "\n".join(rows)


def report(res: Results, out: Path | None) -> int:
    """Print the table and the summary of a run, write it into ``out``; return the exit code."""
    print(format_table(res))
    fin = res.final()
    print("final (max over points, last cycle): " + ", ".join(f"{b} {fin[b]:.3e}" for b in res.blocks))
    print(f"max joint-limit violation: {res.limit_violation.get('position', 0.0):.3g} rad; "
          f"wall time {res.wall_time_s:.2f} s for {res.steps} steps")
    if "max_constraint_violation" in res.meta:
        print(f"max constraint violation |v(q)|: {res.meta['max_constraint_violation']:.3g} m")
    if out is not None:
        res.save(out)
        print(f"wrote {out / 'result.npz'} and {out / 'summary.json'}")
    if res.interrupted:
        print(f"interrupted after {res.cycles} completed cycles", file=sys.stderr)
        return EXIT_SIGINT
    if res.diverged:
        print(f"diverged: {res.stop_reason}", file=sys.stderr)
        return EXIT_DIVERGED
    return EXIT_OK


def run(scenario: str, cycles: int | None, out: str | None, view: ViewOptions | None = None, *,
        plant: str | None = None) -> int:
    """Run a scenario file (or the embedded default by name), report it and write ``out``."""
    from ..scenario import load_scenario, run_scenario, scenario_warnings, with_plant

    sc = load_scenario(scenario)
    if plant is not None:
        sc = with_plant(sc, plant)
    for warning in scenario_warnings(sc):
        print(f"warning: {warning}", file=sys.stderr)
    view = view if view is not None else ViewOptions()
    view.check_cycles(cycles if cycles is not None else sc.simulation.cycles)
    if view.html is not None or view.viz:  # refuse a mesh outside the allowed folders before the run, not after
        from ..robot import check_mesh_paths
        from ..scenario import load_scenario_robot

        robot = load_scenario_robot(sc.robot)
        if robot.urdf_path is not None:
            check_mesh_paths(robot.urdf_path, robot.package_dirs, roots=robot.mesh_roots or None)
    prog = _Progress(sc.name)
    try:
        res = run_scenario(sc, cycles=cycles, progress=prog, record=True if view.needs_trajectory else None)
    finally:
        prog.close()
    code = report(res, Path(out) if out else None)
    if not res.interrupted:
        view.render(res, sc)
    return code


def paper(cycles: int, out: str, ideal: bool) -> int:
    from ..studies import format_paper, run_paper, write_paper

    prog = _Progress("paper")
    try:
        report = run_paper(cycles, ideal=ideal, progress=prog)
    finally:
        prog.close()
    if report.pd.results.cycles == 0:
        print(f"no cycle completed: {report.pd.results.stop_reason}", file=sys.stderr)
        return EXIT_SIGINT if report.pd.results.interrupted else EXIT_DIVERGED
    print(format_paper(report))
    try:
        paths = write_paper(report, out)
    except OSError as exc:
        return bad_input(f"--out: cannot write into {out!r}: {exc.strerror or exc}")
    print(f"wrote {len(paths)} files into {out}: " + ", ".join(p.name for p in paths))
    if report.pd.results.interrupted or (report.generic is not None and report.generic.results.interrupted):
        return EXIT_SIGINT
    if report.pd.results.diverged:
        print(f"diverged: {report.pd.results.stop_reason}", file=sys.stderr)
        return EXIT_DIVERGED
    return EXIT_OK


def robots() -> int:
    """``cyclic-arm robots``: the fixed-base arms that load, then the names that are refused and why."""
    from ..robot import available_robots

    groups = available_robots()
    refused = groups.pop("refused", [])
    for group, names in groups.items():
        print(f"{group} (fixed-base arms that load): {', '.join(names)}")
    if refused:
        print(f"refused (not a fixed-base arm with revolute/prismatic joints only): {', '.join(refused)}")
    print("or any URDF file: [robot] urdf = \"path/to/arm.urdf\"")
    return EXIT_OK


def laws() -> int:
    from ..laws import LAWS

    width = max(len(k) for k in LAWS)
    for name in sorted(LAWS):
        print(f"{name:<{width}}  {LAWS[name].description}")
    return EXIT_OK


def native_kernels() -> int:
    from .. import native

    for name in native.KERNELS:
        try:
            module = native.kernel(name)
        except NativeBuildError as exc:
            sys.stderr.write(f"error: {exc}\n")
            return EXIT_NO_NATIVE
        print(f"{name}: {module.__file__}")
    return EXIT_OK


def cmd_run(args: argparse.Namespace) -> int:
    """``cyclic-arm run SCENARIO``."""
    return run(args.scenario, args.cycles, args.out, ViewOptions.from_args(args), plant=args.plant)


def cmd_demo(args: argparse.Namespace) -> int:
    """``cyclic-arm demo``: the embedded default scenario."""
    return run("two_link_paper", args.cycles, args.out, ViewOptions.from_args(args), plant=args.plant)


def cmd_paper(args: argparse.Namespace) -> int:
    """``cyclic-arm paper``: Section 4's experiment."""
    return paper(args.cycles, args.out, args.ideal)


def cmd_robots(args: argparse.Namespace) -> int:
    """``cyclic-arm robots``."""
    return robots()


def cmd_laws(args: argparse.Namespace) -> int:
    """``cyclic-arm laws``."""
    return laws()


def cmd_native(args: argparse.Namespace) -> int:
    """``cyclic-arm native``: build the compiled kernels now."""
    return native_kernels()
