"""Command-line interface: ``cyclic-arm run | demo | robots | laws | check | bases | region | sweep``.

Exit codes: 0 finished, 2 bad input (one line on stderr: ``error: field: problem``),
3 diverged, 4 infeasible plan (``check``), 130 interrupted by SIGINT, 143 by SIGTERM. Completed cycles of an
interrupted or diverged run are still written when ``--out`` is given.
"""

from __future__ import annotations

import argparse
import signal
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from .errors import CyclicArmError
from .results import Results

__all__ = ["main"]

EXIT_OK, EXIT_BAD_INPUT, EXIT_DIVERGED, EXIT_SIGINT, EXIT_SIGTERM = 0, 2, 3, 130, 143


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
            sys.stderr.write(f"\r{self.label} [{'#' * fill}{'.' * (width - fill)}] {done}/{total} cycles{end}")
            sys.stderr.flush()

    def close(self) -> None:
        if self.shown and self.tty:
            sys.stderr.write("\n")


def format_table(res: Results) -> str:
    """Per-cycle table of the max error over points, one column per slow-state block."""
    head = f"{'cycle':>5}  " + "  ".join(f"{b:>13}" for b in res.blocks)
    rows = [head, "-" * len(head)]
    for h, row in enumerate(res.max_errors()):
        rows.append(f"{h + 1:>5}  " + "  ".join(f"{x:>13.3e}" for x in row))
    return "\n".join(rows)


def _report(res: Results, out: Path | None) -> int:
    print(format_table(res))
    fin = res.final()
    print("final (max over points, last cycle): " + ", ".join(f"{b} {fin[b]:.3e}" for b in res.blocks))
    print(f"max joint-limit violation: {res.limit_violation.get('position', 0.0):.3g} rad; "
          f"wall time {res.wall_time_s:.2f} s for {res.steps} steps")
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


def _run(scenario: str, cycles: int | None, out: str | None) -> int:
    from .scenario import load_scenario, run_scenario

    sc = load_scenario(scenario)
    prog = _Progress(sc.name)
    try:
        res = run_scenario(sc, cycles=cycles, progress=prog)
    finally:
        prog.close()
    return _report(res, Path(out) if out else None)


def _robots() -> int:
    from .robot import available_robots

    for group, names in available_robots().items():
        print(f"{group}: {', '.join(names)}")
    print("or any URDF file: [robot] urdf = \"path/to/arm.urdf\"")
    return EXIT_OK


def _laws() -> int:
    from .laws import LAWS

    width = max(len(k) for k in LAWS)
    for name in sorted(LAWS):
        print(f"{name:<{width}}  {LAWS[name].description}")
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``cyclic-arm``."""
    p = _Parser(prog="cyclic-arm", description="Cyclic control of robot arms (Lucibello & Panzieri).")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    run = sub.add_parser("run", help="run a scenario file")
    run.add_argument("scenario", help="scenario TOML file")
    run.add_argument("--cycles", type=int, help="override [simulation] cycles")
    run.add_argument("--out", help="directory for result.npz and summary.json")
    demo = sub.add_parser("demo", help="run the embedded default: the paper's two-link arm on its cycle")
    demo.add_argument("--cycles", type=int, help="number of cycles (default 40)")
    demo.add_argument("--out", help="directory for result.npz and summary.json")
    sub.add_parser("robots", help="list the robot names that can be loaded")
    sub.add_parser("laws", help="list the update laws")
    from .design_cli import add_commands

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
        if args.command in ("run", "demo"):
            if args.cycles is not None and args.cycles < 1:
                raise SystemExit(_bad("--cycles: must be a positive integer"))
            scenario = args.scenario if args.command == "run" else "two_link_paper"
            code = _run(scenario, args.cycles, args.out)
        elif args.command == "robots":
            code = _robots()
        elif hasattr(args, "handler"):
            code = args.handler(args)
        else:
            code = _laws()
    except CyclicArmError as exc:
        return _bad(str(exc))
    except KeyboardInterrupt:
        return EXIT_SIGTERM if state["signal"] == signal.SIGTERM else EXIT_SIGINT
    finally:
        signal.signal(signal.SIGTERM, previous)
    if state["signal"] == signal.SIGTERM:
        return EXIT_SIGTERM
    return code


def _bad(message: str) -> int:
    sys.stderr.write(f"error: {message}\n")
    return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())
