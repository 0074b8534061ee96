"""The handlers of ``cyclic-arm run | demo | paper | robots | laws | native``.

Each takes the parsed arguments and returns an exit code (:mod:`.codes`).
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import uuid
from collections.abc import Callable, Iterator
from contextlib import AbstractContextManager
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import ConfigError, NativeBuildError
from ..results import Results
from .codes import EXIT_DIVERGED, EXIT_NO_NATIVE, EXIT_OK, EXIT_SIGINT, bad_input
from .progress import RunProgress as _Progress
from .view import ViewOptions

if TYPE_CHECKING:
    from ..scenario import Scenario

__all__ = ["cmd_demo", "cmd_laws", "cmd_native", "cmd_paper", "cmd_robots", "cmd_run", "format_table", "report"]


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


def report(res: Results, out: Path | None, *, run_id: str | None = None,
           while_waiting: Callable[[str], AbstractContextManager] | None = None) -> int:
    """Print the table and the summary of a run, write it into ``out``; return the exit code.

    A save that runs out of memory with a recorded trajectory is done again without it, and
    the trajectory's absence is said on stderr, as is a trajectory the run truncated or dropped.
    A save that cannot be written (a full disk) is one ``error:`` line naming the file and what
    ``out`` still holds, exit 2.

    Args:
        res: the run.
        out: the directory to save into, or None.
        run_id: the run id of the saved pair (see :meth:`Results.save`); default a new one.
        while_waiting: the context the save waits in while another process holds ``out``.
    """
    print(format_table(res))
    fin = res.final()
    print("final (max over points, last cycle): " + ", ".join(f"{b} {fin[b]:.3e}" for b in res.blocks))
    print(f"max joint-limit violation: {res.limit_violation.get('position', 0.0):.3g} rad; "
          f"wall time {res.wall_time_s:.2f} s for {res.steps} steps")
    if "max_constraint_violation" in res.meta:
        print(f"max constraint violation |v(q)|: {res.meta['max_constraint_violation']:.3g} m")
    if out is not None:
        run_id = run_id if run_id is not None else uuid.uuid4().hex
        try:
            try:
                res.save(out, run_id=run_id, while_waiting=while_waiting)
            except MemoryError:
                if res.trajectory is None:
                    raise
                res.trajectory = None  # the cycles are small; the trajectory is what did not fit
                res.meta["trajectory_incomplete"] = "not written: saving it ran out of memory"
                res.save(out, run_id=run_id, while_waiting=while_waiting)
        except OSError as exc:
            name = exc.filename if exc.filename is not None else str(out)
            return bad_input(f"--out: cannot write {name!r}: {exc.strerror or exc}; this run was not saved, "
                             f"{_left_in(out, run_id)}")
        print(f"wrote {out / 'result.npz'} and {out / 'summary.json'}")
    if "trajectory_incomplete" in res.meta:
        print(f"warning: recorded trajectory {res.meta['trajectory_incomplete']}", file=sys.stderr)
    if res.interrupted:
        note = res.meta.get("analysis_incomplete")
        print(f"interrupted after {res.cycles} completed cycles" + (f"; {note}" if note else ""), file=sys.stderr)
        return EXIT_SIGINT
    if res.diverged:
        print(f"diverged: {res.stop_reason}", file=sys.stderr)
        return EXIT_DIVERGED
    return EXIT_OK


def _saved_run_id(out: Path) -> str | None:
    """The run id of the summary in ``out`` (None when there is none, or it is not one of ours)."""
    import json

    from ..io import read_regular_file

    try:
        summ = json.loads(read_regular_file(out / "summary.json", limit=1 << 30))
    except (OSError, ValueError, RecursionError):
        return None
    run_id = summ.get("run_id") if isinstance(summ, dict) else None
    return run_id if isinstance(run_id, str) else None


def _left_in(out: Path, run_id: str) -> str:
    """What a save of the run ``run_id`` that did not complete left in ``out``, judged by the run id found there."""
    saved = _saved_run_id(out)
    if saved is None:
        return f"{out} holds no loadable result"
    if saved == run_id:
        return f"{out} holds this run"
    return f"{out} still holds the previous result"


#: Interrupts held during a save before the next one aborts it.
_ABORT_SAVE_AFTER = 3


def _interrupted_after_run(res: Results, sc: Scenario) -> Results:
    """The Results of a run whose analysis (``run_scenario``'s work after the cycles) was interrupted.

    They are marked interrupted, so nobody takes them for a finished run; ``meta`` says which
    of the analysis' facts are missing.
    """
    res.meta.setdefault("scenario", sc.name)
    missing = [key for key in ("slow_radius",) if key not in res.meta]
    note = "the analysis after the simulation was interrupted" + (
        f" ({', '.join(missing)} not computed)" if missing else ""
    )
    res.meta["analysis_incomplete"] = note
    if not res.interrupted:
        res.interrupted, res.stop_reason = True, "interrupted after the simulation"
    return res


def _after_aborted_save(out: Path, run_id: str) -> str:
    """The line that says what an aborted save of the run ``run_id`` left in ``out``, judged from its summary alone.

    The summary is written last and removed before the npz is replaced, so a summary present
    describes the npz beside it: this run's when it carries this run's id, else the previous one's.
    """
    pair = f"{out / 'result.npz'} and {out / 'summary.json'}"
    saved = _saved_run_id(out)
    if saved == run_id:
        return f"interrupted at the end of the save: {pair} of this run were written"
    return f"interrupted during the save: {pair} of this run were not written; {_left_in(out, run_id)}"


def _report_shielded(res: Results, out: Path) -> int:
    """:func:`report` with ``out``, Ctrl-C and SIGTERM held until the save is complete.

    A held signal is said in one line when it arrives, and delivered after the report, so
    the exit code is that of the signal (130, 143). The third one aborts the save: the atomic
    writers remove their temporary files and one line says what was not written. While the
    save waits for another process (a sweep) to release ``out``, one line says so and for whom,
    and the first signal ends the wait: nothing has been written then.
    """
    from ..io import held_interrupts

    def on_hold(signum: int, count: int) -> None:
        left = _ABORT_SAVE_AFTER - count
        sys.stderr.write(
            f"interrupt: finishing the save into {out} first "
            f"(interrupt {left} more time{'s' if left > 1 else ''} to abort it)\n"
        )
        sys.stderr.flush()

    held = None
    waiting: dict[str, str | None] = {"holder": None}  # who the save is waiting for, while it waits
    run_id = uuid.uuid4().hex

    @contextlib.contextmanager
    def while_waiting(holder: str) -> Iterator[None]:
        sys.stderr.write(f"waiting for {holder} to release {out} before saving this run "
                         "(Ctrl-C stops without saving it)\n")
        sys.stderr.flush()
        assert held is not None
        waiting["holder"] = holder
        held.abort_after = len(held.signals) + 1  # nothing is being written yet: the next signal stops the wait
        yield
        waiting["holder"] = None  # the lock is ours: from here the save is shielded as usual
        held.abort_after = _ABORT_SAVE_AFTER

    try:
        with held_interrupts(on_hold=on_hold, abort_after=_ABORT_SAVE_AFTER) as held:
            code = report(res, out, run_id=run_id, while_waiting=while_waiting)
    except KeyboardInterrupt:
        if held is None or not held.aborted:  # not the abort: raised before the shield was up
            raise
        if waiting["holder"] is not None:
            sys.stderr.write(f"interrupted while waiting for {waiting['holder']} to release {out}: this run was not "
                             f"saved; {_left_in(out, run_id)}\n")
        else:
            sys.stderr.write(_after_aborted_save(out, run_id) + "\n")
        held.deliver()
        return EXIT_SIGINT
    if held.signals:
        sys.stderr.write(
            f"interrupted during the save, which was completed first: {out} holds this run's {res.cycles} cycles\n"
        )
        held.deliver()  # the exit code is the signal's (the CLI turns it into 130 or 143)
    return code


def run(scenario: str, cycles: int | None, out: str | None, view: ViewOptions | None = None, *,
        plant: str | None = None) -> int:
    """Run a scenario file (or the embedded default by name), report it and write ``out``.

    Interrupts: Ctrl-C (or SIGTERM) during the cycles stops the run and its completed cycles are
    written; during the analysis after the run (the slow radius), the completed run is written,
    marked interrupted; during the save, the save is completed first (see :func:`_report_shielded`).
    """
    from ..io import block_interrupts, unblock_interrupts
    from ..scenario import load_scenario, run_scenario, scenario_warnings
    from ..sim.core import keep_results

    if out is not None and not out:  # an empty --out asks for results and would silently write none
        raise ConfigError("must be a directory path, got ''", field="--out")
    sc = load_scenario(scenario, plant=plant)  # --plant decides which [plant] keys the scenario may set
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
    with keep_results() as kept:
        try:
            try:
                with prog.intervals():
                    res = run_scenario(sc, cycles=cycles, progress=prog, record=True if view.needs_trajectory else None)
                if out:  # from here a signal waits for the save's shield instead of losing the run
                    block_interrupts()
            finally:
                prog.close()
        except KeyboardInterrupt:
            if not kept:  # interrupted while the run was being built: no cycle exists to write
                print("interrupted before the simulation started: no cycle to write", file=sys.stderr)
                raise
            res = _interrupted_after_run(kept[-1], sc)
    auto = res.meta.get("eps_auto")
    if auto is not None:  # why this ε: the criterion of cyclic_arm.control.eps_auto
        print(auto["reason"], file=sys.stderr)
    try:
        code = report(res, None) if not out else _report_shielded(res, Path(out))
    finally:
        unblock_interrupts()  # the shield has unblocked already, unless it was never reached
    if not res.interrupted:
        view.render(res, sc)
    return code


def paper(cycles: int, out: str, ideal: bool) -> int:
    from ..studies import format_paper, run_paper, write_paper

    prog = _Progress("paper")
    try:
        with prog.intervals():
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
        print(f"refused (floating base or SDF model): {', '.join(refused)}")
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
