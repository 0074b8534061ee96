"""Command-line interface: ``cyclic-arm run | demo | paper | robots | laws | native | check | bases | region | sweep``.

Exit codes: 0 finished, 2 bad input (one line on stderr: ``error: field: problem``),
3 diverged, 4 infeasible plan (``check``), 5 a compiled kernel cannot be built here
(``native``, or ``[simulation] step = "native"``), 130 interrupted by SIGINT, 143 by SIGTERM.
Completed cycles of an interrupted or diverged run are still written when ``--out`` is given.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..errors import ConfigError, CyclicArmError, NativeBuildError
from ..results import Results
from .view import ViewOptions, add_view_arguments

__all__ = ["main"]

EXIT_OK, EXIT_BAD_INPUT, EXIT_DIVERGED, EXIT_NO_NATIVE, EXIT_SIGINT, EXIT_SIGTERM = 0, 2, 3, 5, 130, 143


class _Terminated(KeyboardInterrupt):
    """Raised by the SIGTERM handler so a run stops like on Ctrl-C."""


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line on stderr and exit code 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        sys.stderr.write(f"error: {self.prog}: {message}\n")
        raise SystemExit(EXIT_BAD_INPUT)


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


def _report(res: Results, out: Path | None) -> int:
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


def _run(scenario: str, cycles: int | None, out: str | None, view: ViewOptions | None = None) -> int:
    from ..scenario import load_scenario, run_scenario, scenario_warnings

    sc = load_scenario(scenario)
    for warning in scenario_warnings(sc):
        print(f"warning: {warning}", file=sys.stderr)
    view = view if view is not None else ViewOptions()
    view.check_cycles(cycles if cycles is not None else sc.simulation.cycles)
    prog = _Progress(sc.name)
    try:
        res = run_scenario(sc, cycles=cycles, progress=prog, record=True if view.needs_trajectory else None)
    finally:
        prog.close()
    code = _report(res, Path(out) if out else None)
    if not res.interrupted:
        view.render(res, sc)
    return code


def _paper(cycles: int, out: str, ideal: bool) -> int:
    from ..studies import format_paper, run_paper, write_paper

    if Path(out).exists() and not Path(out).is_dir():
        return _bad(f"--out: {out!r} exists and is not a directory")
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
        return _bad(f"--out: cannot write into {out!r}: {exc.strerror or exc}")
    print(f"wrote {len(paths)} files into {out}: " + ", ".join(p.name for p in paths))
    if report.pd.results.interrupted or (report.generic is not None and report.generic.results.interrupted):
        return EXIT_SIGINT
    if report.pd.results.diverged:
        print(f"diverged: {report.pd.results.stop_reason}", file=sys.stderr)
        return EXIT_DIVERGED
    return EXIT_OK


def _robots() -> int:
    from ..robot import available_robots

    for group, names in available_robots().items():
        print(f"{group}: {', '.join(names)}")
    print("or any URDF file: [robot] urdf = \"path/to/arm.urdf\"")
    return EXIT_OK


def _laws() -> int:
    from ..laws import LAWS

    width = max(len(k) for k in LAWS)
    for name in sorted(LAWS):
        print(f"{name:<{width}}  {LAWS[name].description}")
    return EXIT_OK


def _native() -> int:
    from .. import native

    for name in native.KERNELS:
        try:
            module = native.kernel(name)
        except NativeBuildError as exc:
            sys.stderr.write(f"error: {exc}\n")
            return EXIT_NO_NATIVE
        print(f"{name}: {module.__file__}")
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``cyclic-arm``."""
    p = _Parser(prog="cyclic-arm", description="Cyclic control of robot arms (Lucibello & Panzieri).")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    run = sub.add_parser("run", help="run a scenario file")
    run.add_argument("scenario", help="scenario TOML file")
    run.add_argument("--cycles", type=int, help="override [simulation] cycles")
    run.add_argument("--out", help="directory for result.npz and summary.json")
    add_view_arguments(run)
    demo = sub.add_parser("demo", help="run the embedded default: the paper's two-link arm on its cycle")
    demo.add_argument("--cycles", type=int, help="number of cycles (default 40)")
    demo.add_argument("--out", help="directory for result.npz and summary.json")
    add_view_arguments(demo)
    paper = sub.add_parser("paper", help="reproduce Section 4's two-link experiment (figures 3-8, summary.json)")
    paper.add_argument("--cycles", type=int, default=50, help="number of cycles (default 50)")
    paper.add_argument("--out", default="runs/paper", help="output directory (default runs/paper)")
    paper.add_argument("--ideal", action="store_true", help="exact encoder and true velocity (no quantisation)")
    sub.add_parser("robots", help="list the robot names that can be loaded")
    sub.add_parser("laws", help="list the update laws")
    sub.add_parser("native", help="build the compiled kernels now (else built on first use); print where they are")
    from .design import add_commands

    add_commands(sub)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit code."""
    args = build_parser().parse_args(argv)
    state = {"signal": None}

    def on_term(signum, frame):
        state["signal"] = signum
        raise _Terminated()

    previous = signal.signal(signal.SIGTERM, on_term)
    try:
        for flag, is_dir in (("out", True), ("plots", True), ("html", False)):
            if getattr(args, flag, None):
                check_output_path(args.__dict__[flag], f"--{flag}", directory=is_dir)
        if args.command in ("run", "demo", "paper"):
            if args.cycles is not None and args.cycles < 1:
                raise SystemExit(_bad("--cycles: must be a positive integer"))
        if args.command == "paper":
            code = _paper(args.cycles, args.out, args.ideal)
        elif args.command in ("run", "demo"):
            scenario = args.scenario if args.command == "run" else "two_link_paper"
            code = _run(scenario, args.cycles, args.out, ViewOptions.from_args(args))
        elif args.command == "robots":
            code = _robots()
        elif args.command == "native":
            code = _native()
        elif hasattr(args, "handler"):
            code = args.handler(args)
        else:
            code = _laws()
    except NativeBuildError as exc:  # one line; `cyclic-arm native` shows the compiler's output
        sys.stderr.write(f"error: {str(exc).splitlines()[0]} (`cyclic-arm native` shows the compiler's output)\n")
        return EXIT_NO_NATIVE
    except CyclicArmError as exc:
        return _bad(str(exc))
    except OSError as exc:  # e.g. the disk filled up while writing results
        return _bad(f"cannot write {exc.filename!r}: {exc.strerror or exc}")
    except KeyboardInterrupt:
        return EXIT_SIGTERM if state["signal"] == signal.SIGTERM else EXIT_SIGINT
    finally:
        signal.signal(signal.SIGTERM, previous)
    if state["signal"] == signal.SIGTERM:
        return EXIT_SIGTERM
    return code


def check_output_path(path: str, flag: str, *, directory: bool) -> None:
    """Refuse, before any work, an output path that cannot be written.

    A directory path must not be an existing file; a file path must not be a directory;
    the nearest existing ancestor must be a writable directory. Nothing is created here.

    Raises:
        ConfigError: naming ``flag``.
    """
    p = Path(path).expanduser().absolute()
    if directory and p.exists() and not p.is_dir():
        raise ConfigError(f"{path!r} exists and is not a directory", field=flag)
    if not directory and p.is_dir():
        raise ConfigError(f"{path!r} is a directory; give a file name", field=flag)
    anc = p if directory else p.parent
    while not anc.exists():
        anc = anc.parent
    if not anc.is_dir():
        raise ConfigError(f"cannot create {path!r}: {str(anc)!r} is not a directory", field=flag)
    if not os.access(anc, os.W_OK | os.X_OK):
        raise ConfigError(f"cannot create {path!r}: {str(anc)!r} is not writable", field=flag)


def _bad(message: str) -> int:
    sys.stderr.write(f"error: {message}\n")
    return EXIT_BAD_INPUT

