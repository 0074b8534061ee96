"""Command-line interface: ``cyclic-arm run | demo | paper | robots | laws | native | check | bases | region | sweep``.

One parser, one handler table (:data:`HANDLERS`), the exit codes of :mod:`.codes`, and one
check of the output paths (:mod:`.paths`) before any work. Completed cycles of an
interrupted or diverged run are still written when ``--out`` is given.
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
import warnings
from collections.abc import Callable, Sequence
from functools import partial

from ..checks import number
from ..errors import CyclicArmError, NativeBuildError
from . import commands, design
from .codes import EXIT_BAD_INPUT, EXIT_NO_NATIVE, EXIT_SIGINT, EXIT_SIGTERM, bad_input
from .design import add_commands as add_design_commands
from .design import flag_type
from .paths import OUTPUT_FLAGS, check_output_path
from .view import add_view_arguments

__all__ = ["HANDLERS", "build_parser", "main"]

#: Subcommand -> handler (parsed arguments -> exit code).
HANDLERS: dict[str, Callable[[argparse.Namespace], int]] = {
    "run": commands.cmd_run,
    "demo": commands.cmd_demo,
    "paper": commands.cmd_paper,
    "robots": commands.cmd_robots,
    "laws": commands.cmd_laws,
    "native": commands.cmd_native,
    "check": design.cmd_check,
    "bases": design.cmd_bases,
    "region": design.cmd_region,
    "sweep": design.cmd_sweep,
}


class _Terminated(KeyboardInterrupt):
    """Raised by the SIGTERM handler so a run stops like on Ctrl-C."""


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line on stderr and exit code 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        sys.stderr.write(f"error: {self.prog}: {message}\n")
        raise SystemExit(EXIT_BAD_INPUT)


#: A cycle count: a whole number (``1e6`` is accepted, so the budget, not the parser, refuses a
#: huge one; :func:`main` refuses one below 1).
_cycles = flag_type(float, partial(number, integer=True), "a positive integer")


#: Range of ``--speed``: outside it a live playback would last years or show no frame.
SPEED_RANGE = (1e-3, 1e3)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``cyclic-arm``."""
    p = _Parser(prog="cyclic-arm", description="Cyclic control of robot arms (Lucibello & Panzieri).")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    run = sub.add_parser("run", help="run a scenario file")
    run.add_argument("scenario", help="scenario TOML file")
    run.add_argument("--cycles", type=_cycles, help="override [simulation] cycles")
    run.add_argument("--out", help="directory for result.npz and summary.json")
    run.add_argument("--plant", help="override [plant] engine: pinocchio (ours) or mujoco")
    add_view_arguments(run)
    demo = sub.add_parser("demo", help="run the embedded default: the paper's two-link arm on its cycle")
    demo.add_argument("--cycles", type=_cycles, help="number of cycles (default 40)")
    demo.add_argument("--out", help="directory for result.npz and summary.json")
    demo.add_argument("--plant", help="the plant: pinocchio (ours, the default) or mujoco")
    add_view_arguments(demo)
    paper = sub.add_parser("paper", help="reproduce Section 4's two-link experiment (figures 3-8, summary.json)")
    paper.add_argument("--cycles", type=_cycles, default=50, help="number of cycles (default 50)")
    paper.add_argument("--out", default="runs/paper", help="output directory (default runs/paper)")
    paper.add_argument("--ideal", action="store_true", help="exact encoder and true velocity (no quantisation)")
    sub.add_parser("robots", help="list the robot names that can be loaded")
    sub.add_parser("laws", help="list the update laws")
    sub.add_parser("native", help="build the compiled kernels now (else built on first use); print where they are")
    add_design_commands(sub)
    return p


def _one_line(message, category, filename, lineno, file=None, line=None) -> None:
    """Show the package's own warnings as one ``warning:`` line on stderr; others as Python does."""
    if category.__module__.startswith("cyclic_arm."):
        sys.stderr.write("warning: " + " ".join(str(message).split()) + "\n")
    else:
        _python_showwarning(message, category, filename, lineno, file, line)


_python_showwarning = warnings.showwarning


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit code."""
    with warnings.catch_warnings():
        warnings.showwarning = _one_line
        return _main(argv)


def _main(argv: Sequence[str] | None) -> int:
    args = build_parser().parse_args(argv)
    state = {"signal": None}

    def on_term(signum, frame):
        state["signal"] = signum
        raise _Terminated()

    previous = signal.signal(signal.SIGTERM, on_term)
    try:
        for flag, is_dir in OUTPUT_FLAGS.items():
            if getattr(args, flag, None):
                check_output_path(getattr(args, flag), f"--{flag}", directory=is_dir)
        if args.command in ("run", "demo", "paper") and args.cycles is not None and args.cycles < 1:
            return bad_input("--cycles: must be a positive integer")
        speed = getattr(args, "speed", None)
        if speed is not None and not (math.isfinite(speed) and SPEED_RANGE[0] <= speed <= SPEED_RANGE[1]):
            lo, hi = SPEED_RANGE
            return bad_input(f"--speed: must be a finite number > 0, in [{lo:g}, {hi:g}] (times real time), "
                             f"got {speed:g}")
        code = HANDLERS[args.command](args)
    except NativeBuildError as exc:  # one line; `cyclic-arm native` shows the compiler's output
        sys.stderr.write(f"error: {str(exc).splitlines()[0]} (`cyclic-arm native` shows the compiler's output)\n")
        return EXIT_NO_NATIVE
    except CyclicArmError as exc:
        return bad_input(str(exc))
    except OSError as exc:  # e.g. the disk filled up while writing results
        where = f"{exc.filename!r}" if exc.filename is not None else f"the output of {args.command!r}"
        return bad_input(f"cannot write {where}: {exc.strerror or exc}")
    except MemoryError as exc:  # a size no budget foresaw: one line, as for every refusal
        detail = f" ({exc})" if str(exc) else ""
        return bad_input(f"{args.command}: ran out of memory{detail}; choose smaller sizes (cycles, points, "
                         "samples, runs), or set CYCLIC_ARM_MAX_MEMORY [bytes] lower so the budget refuses them "
                         "before the work starts")
    except KeyboardInterrupt:
        return EXIT_SIGTERM if state["signal"] == signal.SIGTERM else EXIT_SIGINT
    finally:
        signal.signal(signal.SIGTERM, previous)
    if state["signal"] == signal.SIGTERM:
        return EXIT_SIGTERM
    return code
