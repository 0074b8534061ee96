"""The design-analysis subcommands of ``cyclic-arm``: check, bases, region, sweep.

Each ``cmd_*`` takes the parsed arguments and returns an exit code; :func:`add_commands`
adds their parsers to the CLI's subparsers. Exit codes as in :mod:`.codes`.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import io
import sys
from collections.abc import Callable, Iterator
from dataclasses import replace
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from ..checks import count, positive_number
from ..errors import ConfigError
from ..io import atomic_write_bytes
from .codes import EXIT_INCOMPLETE, EXIT_INFEASIBLE, EXIT_OK, EXIT_SIGINT

__all__ = ["add_commands", "cmd_bases", "cmd_check", "cmd_region", "cmd_sweep", "flag_type"]

T = TypeVar("T")


def flag_type(parse: Callable[[str], Any], check: Callable[[Any, str], T], what: str) -> Callable[[str], T]:
    """An argparse ``type``: the flag's text read by ``parse``, then refused or kept by ``check``.

    ``check`` is one of :mod:`cyclic_arm.checks` (called with an empty field: argparse names the
    flag). A text ``parse`` cannot read is "must be {what}, got 'text'"; a value ``check``
    refuses gets its message. Both are :class:`argparse.ArgumentTypeError`, one line on stderr.
    """

    def convert(text: str) -> T:
        try:
            val = parse(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}") from None
        try:
            return check(val, "")
        except ConfigError as exc:
            raise argparse.ArgumentTypeError(exc.message) from None

    return convert


#: A positive integer, written as one (``2``, not ``2.0`` or ``1e4``).
_positive_int = flag_type(int, count, "a positive integer")
#: A finite number > 0.
_positive_float = flag_type(float, positive_number, "a number")
#: A positive integer, ``1e4`` accepted.
_whole_count = flag_type(float, count, "a positive integer")


#: Most samples per interval of ``check``: the plan keeps q, q̇, q̈ and τ at every sample,
#: so 10⁵ samples cost about 3 MB per joint and interval.
MAX_SAMPLES = 10**5


def _samples(text: str) -> int:
    """``--samples``: a positive integer (``1e4`` accepted) of at most :data:`MAX_SAMPLES`."""
    val = _whole_count(text)
    if val > MAX_SAMPLES:
        raise argparse.ArgumentTypeError(
            f"{val:.3g} samples per interval need about {val * 4 * 8 * 8 / 1024**2:.3g} MiB per joint and interval "
            f"and more in the manipulability pass; over the limit of {MAX_SAMPLES:g}")
    return val


def _plan_csv(rep) -> bytes:
    p, names = rep.plan, rep.joints
    buf = io.StringIO()
    wr = csv.writer(buf, lineterminator="\n")
    wr.writerow(["t", "interval"] + [f"{k}_{j}" for k in ("q", "v", "a", "tau") for j in names])
    for i in range(p.t.size):
        wr.writerow([repr(float(p.t[i])), int(p.interval[i]) + 1]
                    + [repr(float(x)) for x in np.concatenate([p.q[i], p.v[i], p.a[i], p.tau[i]])])
    return buf.getvalue().encode()


def _task_table(sc, robot) -> str:
    """The requested positions next to the joint points found and where they put the frame."""
    task = sc.task
    lines = [f"task-space cycle of {task.frame!r}: joint points from inverse kinematics",
             f"{'point':>5}  {'requested [m]':<28} {'reached [m]':<28} {'residual [m]':>12}  joint point [rad]"]
    for k, (target, q) in enumerate(zip(task.targets, task.joint_points, strict=True)):
        reached = robot.frame_position(np.array(q), task.frame)
        fmt = ", ".join
        lines.append(f"{k + 1:>5}  {'(' + fmt(f'{x:.4f}' for x in target) + ')':<28} "
                     f"{'(' + fmt(f'{x:.4f}' for x in reached) + ')':<28} "
                     f"{np.linalg.norm(reached - np.array(target)):>12.3g}  [{fmt(f'{x:.4f}' for x in q)}]")
    return "\n".join(lines)


@contextlib.contextmanager
def _as_flags() -> Iterator[None]:
    """A ConfigError of an API argument (``max_radius``) renamed to the command's flag (``--max-radius``)."""
    try:
        yield
    except ConfigError as exc:
        if exc.field in ("samples", "levels", "cycles", "max_radius"):
            raise ConfigError(exc.message, field="--" + exc.field.replace("_", "-")) from None
        raise


def check_budget(sc, samples: int) -> None:
    """Refuse a ``check`` whose slow plan is over the plan budget, before the robot is even loaded."""
    from ..budgets import check_plan_samples

    with _as_flags():
        check_plan_samples(sc.cycle.r, samples)


def cmd_check(args: argparse.Namespace) -> int:
    """``cyclic-arm check SCENARIO``: the slow plan against the limits, before any simulation."""
    from ..scenario import load_scenario
    from .stages import Stages

    sc = load_scenario(args.scenario)
    with Stages(f"check {sc.name}") as stages:
        return _check(sc, args, stages)


def _check(sc, args: argparse.Namespace, stages) -> int:
    """The body of :func:`cmd_check`, naming each stage to ``stages``."""
    from ..analysis.feasibility import check_plan, format_report
    from ..analysis.singularity import NEAR_SINGULAR, manipulability
    from ..scenario import build

    check_budget(sc, args.samples)
    auto = ' and predicting the largest eps for eps = "auto"' if sc.controller.eps == "auto" else ""
    stages.stage(f"loading the robot, building the controller{auto}")
    # the slow plan is the joint points' own, on a surface too (its chart is checked below)
    built = build(replace(sc, constraint=None, forces=None))
    robot, ctrl = built.robot, built.controller
    if sc.task is not None:
        print(_task_table(sc, robot))
    stages.stage(f"planning the slow solution ({args.samples} samples per interval, {robot.nv} joints)")
    rep = check_plan(ctrl, robot, samples=args.samples, disturbance=built.disturbance)
    print(format_report(rep))
    frame = sc.task.frame if sc.task is not None else (sc.constraint.frame if sc.constraint else robot.frame_names[-1])
    stages.stage(f"manipulability of {frame!r} along the plan")
    man = manipulability(rep.plan, robot, frame)
    i = man.worst
    if man.rank == 0:
        print(f"manipulability of {frame!r}: its Jacobian is zero at every configuration tried (the frame does "
              "not move with the joints): no singularity to check")
    else:
        # a rank below min(rows, n) holds at every configuration: say so, and measure σ_min against it
        built_in = "" if man.rank == min(man.rows, robot.nv) else (
            f", rank {man.rank} at generic configurations: the frame moves in {man.rank} "
            f"direction{'s' if man.rank > 1 else ''} by construction, so σ_min is σ_{man.rank}")
        print(f"manipulability of {frame!r} ({man.rows} rows of its Jacobian{built_in}) along the slow solution: "
              f"smallest {man.w.min():.4g}, smallest σ_min/σ_max {man.inverse_condition[i]:.4g} "
              f"at t = {man.t[i]:.4g} s")
    if man.near_singular:
        q = np.round(rep.plan.q[i], 4).tolist()
        print(f"warning: the cycle passes near a singularity of {frame!r} at t = {man.t[i]:.4g} s, q = {q} rad "
              f"(σ_min/σ_max = {man.inverse_condition[i]:.3g} < {NEAR_SINGULAR:g}): small errors there need "
              "large joint motions", file=sys.stderr)
    eps_ok = True
    if sc.constraint is not None:
        stages.stage("the chart of the constraint at the points")
        _chart_warning(sc)
    else:
        stages.stage("predicting the largest eps on the first-order plant")
        eps_ok = _eps_check(
            sc, robot, ctrl, built.options.eps, getattr(built, "eps_auto", None), radius0=rep.slow_radius
        )
    if args.out:
        path = atomic_write_bytes(Path(args.out) / "plan.csv", _plan_csv(rep))
        print(f"wrote {path}")
    return EXIT_OK if rep.feasible and eps_ok else EXIT_INFEASIBLE


def _eps_check(sc, robot, ctrl, eps: float, auto: dict | None = None, *, radius0: float | None = None) -> bool:
    """Print ρ of the cycle on the first-order plant at the scenario's ε and the predicted largest ε.

    ``auto`` is the build's record of how ``eps = "auto"`` chose ε (with its ``predicted_limit`` and
    the ``radius`` there); ``radius0`` the slow closed loop's ρ when the caller has it (the plan's
    report), so that it is not computed again. Returns False when ε is beyond the prediction
    (ρ(ε) ≥ 1, or ε above the first crossing).
    """
    from ..control.epsilon_limit import epsilon_limit, format_limit

    if sc.controller.eps == "auto":
        print(auto["reason"] if auto and auto.get("reason") else f'eps = "auto": {eps:.4g}')
    # the eps-corrected law's "auto" limit rebuilds its maps at each ε: not the scan printed here
    if auto is not None and "predicted_limit" in auto and sc.controller.law != "eps-corrected":
        rep = _auto_limit(ctrl, eps, auto, radius0)
    else:
        rep = epsilon_limit(ctrl, robot, eps, dt=sc.simulation.dt)
    print(format_limit(rep))
    beyond = not rep.within or (rep.bounded and eps > rep.limit)
    if beyond:
        print(f"INFEASIBLE: eps = {eps:.4g} is beyond the predicted largest eps {rep.limit:.4g} for law "
              f"{rep.law!r}: the cycle is predicted to diverge")
    return not beyond


def _auto_limit(ctrl, eps: float, auto: dict, radius0: float | None):
    """The :class:`~cyclic_arm.control.epsilon_limit.EpsilonLimit` of an ε that ``eps = "auto"`` chose.

    Building the scenario has scanned for the largest ε already and computed ρ at the ε it chose
    (``predicted_limit`` and ``radius`` of its record ``auto``, for a controller equal to ``ctrl``):
    nothing is left to compute but ρ at ε = 0 (``radius0``) when the caller does not have it.
    """
    from ..control.epsilon_limit import SEARCH_RANGE, EpsilonLimit

    lo, hi = SEARCH_RANGE
    limit = float(auto["predicted_limit"])
    return EpsilonLimit(
        law=ctrl.law_name,
        eps=float(eps),
        radius=float(auto["radius"]),
        limit=limit,
        search=(lo, hi),
        bounded=limit < hi,
        slow_radius=ctrl.slow_radius if radius0 is None else radius0,
    )


def _chart_warning(sc) -> None:
    """On a surface: warn when a projected point is near the fold of the controller's chart."""
    from ..scenario import build

    built = build(sc)
    hctrl = built.controller
    chart = hctrl.chart
    conds = [chart.condition(q) for q in hctrl.joint_points]
    k = int(np.argmax(conds))
    # indices from 0, as the [constraint] independent key takes them, so that the line can be pasted back
    idx = chart.independent.tolist()
    names = ", ".join(built.robot.joint_names[j] for j in idx)
    print(f"chart ζ = q{idx} ({names}; 0-based, as the [constraint] independent key): largest "
          f"σ_max(J)/σ_min(J_D) at the points {conds[k]:.4g} (point {k + 1}; the run stops beyond 100)")
    if conds[k] > 20.0:
        print(f"warning: point {k + 1} is near the fold of the chart (σ_max(J)/σ_min(J_D) = {conds[k]:.3g}): "
              "choose other independent joints or move the point", file=sys.stderr)


def _warn(message: str) -> None:
    """One ``warning:`` line on stderr."""
    sys.stderr.write(f"warning: {message}\n")


def cmd_bases(args: argparse.Namespace) -> int:
    """``cyclic-arm bases SCENARIO``: slow-solution indices and measured rate per basis."""
    from ..scenario import load_scenario
    from ..studies.bases import compare_bases, format_bases
    from ..sweep.executors import open_executor
    from .stages import Stages

    sc = load_scenario(args.scenario)
    names = [b.strip() for b in args.bases.split(",") if b.strip()]
    if not names:  # an empty table would pass for a comparison
        raise ConfigError(f"must name at least one basis (comma-separated, e.g. poly3,min-energy), got {args.bases!r}",
                          field="--bases")
    with Stages(f"bases {sc.name}") as stages:
        if sc.controller.eps == "auto":
            stages.stage(f'predicting the largest eps of each of the {len(names)} bases for eps = "auto"')
        note = _bases_eps(sc, names)
        print(note, end="")  # before the simulations: the choice of ε is known, the rates take a while
        with open_executor(args.workers, args.scheduler, allow_remote=args.allow_remote_scheduler,
                           warn=_warn) as ex:
            rows = compare_bases(sc, names, executor=ex, progress=stages.stage)
    table = format_bases(rows)
    print(table, end="")
    text = note + "\n" + table
    if args.out:
        print(f"wrote {atomic_write_bytes(Path(args.out) / 'bases.md', text.encode())}")
    return EXIT_OK


def _bases_eps(sc, names: list[str]) -> str:
    """Which ε each basis of ``bases`` runs at, as Markdown lines (ε in s/(kg m²)).

    A number is the scenario's for every basis. ``"auto"`` is resolved per basis, as ``run``
    resolves it for a scenario with that basis (the basis changes the predicted largest ε).
    """
    from ..scenario.build import load_scenario_robot, resolve_eps

    if sc.controller.eps != "auto":
        return f"eps = {sc.controller.eps:g} (the scenario's) for every basis\n"
    robot = load_scenario_robot(sc.robot)
    lines = ['eps = "auto", resolved for each basis:', ""]
    for b in names:
        _, auto = resolve_eps(replace(sc, controller=replace(sc.controller, basis=b)), robot)
        lines.append(f"- {b}: eps = {auto['eps']:.4g} ({auto['why']})")
    return "\n".join(lines) + "\n"


def cmd_region(args: argparse.Namespace) -> int:
    """``cyclic-arm region SCENARIO``: Lyapunov function and sampled region of convergence."""
    from ..scenario import load_scenario
    from ..studies.region import check_region
    from .stages import Stages

    sc = load_scenario(args.scenario)
    with _as_flags():
        check_region(sc, levels=args.levels, samples=args.samples, max_radius=args.max_radius, cycles=args.cycles)
    with Stages(f"region {sc.name}") as stages:
        return _region(sc, args, stages)


def _region(sc, args: argparse.Namespace, stages) -> int:
    """The body of :func:`cmd_region`, naming each stage to ``stages``."""
    from ..analysis.lyapunov import lyapunov
    from ..scenario import build
    from ..scenario.build import load_scenario_robot, resolve_eps
    from ..studies.region import estimate_region
    from ..sweep.executors import open_executor

    if sc.controller.eps == "auto":
        stages.stage('predicting the largest eps for eps = "auto"')
    # "auto" resolved once, here: build and every sample then take the number
    sc, auto = resolve_eps(sc, load_scenario_robot(sc.robot))
    if auto is not None:
        print(auto["reason"])
    stages.stage("building the controller and the Lyapunov function of the slow loop")
    ctrl = build(sc).controller
    lyap = lyapunov(ctrl)
    eig = np.linalg.eigvalsh(lyap.X)
    print(f"slow closed loop: ρ(M) = {np.max(np.abs(np.linalg.eigvals(lyap.M))):.6g}, dim {lyap.M.shape[0]}; "
          f"X of MᵀXM − X = −I has eigenvalues in [{eig[0]:.4g}, {eig[-1]:.4g}]")
    print("V on initial position errors e [rad]: V(e) = eᵀ Xe e, Xe =")
    print(np.array2string(lyap.Xe, precision=4, suppress_small=True))
    with open_executor(args.workers, args.scheduler, allow_remote=args.allow_remote_scheduler,
                       warn=_warn) as ex:
        est = estimate_region(sc, ctrl, levels=args.levels, samples=args.samples, max_radius=args.max_radius,
                              cycles=args.cycles, seed=args.seed, executor=ex,
                              progress=lambda done, total: stages.stage(f"simulating {done}/{total} initial errors"))
    est = replace(est, eps_auto=auto)  # it got the number: say where the number came from
    text = est.format()
    print(text)
    if args.out:
        print(f"wrote {atomic_write_bytes(Path(args.out) / 'region.txt', (text + chr(10)).encode())}")
    return EXIT_OK


#: Most runs of a sweep that get a report (``sweep.md``, ``sweep.png``): beyond it a table or a
#: figure of every run is unreadable, and its rows would have to be held in memory while the
#: sweep streams them into ``sweep.csv``, which has them all.
REPORT_ROWS = 10_000


def cmd_sweep(args: argparse.Namespace) -> int:
    """``cyclic-arm sweep SWEEP.toml``: the combinations on local processes or a Dask cluster.

    ``sweep.csv`` keeps every completed run and never a partial one. On SIGINT/SIGTERM the
    runs under way are dropped, the report covers the completed runs, and the exit code is
    130/143; runs lost with a dead worker, or with a Dask scheduler that stopped answering
    (said in one line when it is noticed, with how long the sweep waits for it), give the same
    files, one ``error:`` line and exit 6 (:data:`~cyclic_arm.cli.codes.EXIT_INCOMPLETE`).
    With ``--scheduler``, Dask's own log lines are silenced for the sweep.
    """
    from ..sweep import SweepIncomplete, SweepInterrupted, format_markdown, load_sweep, plot_sweep, run_sweep
    from ..sweep.executors import open_executor
    from ..sweep.watch import quiet_dask_logging

    spec = load_sweep(args.sweep)
    out = Path(args.out)
    csv_path = out / "sweep.csv"
    total = spec.size
    name = spec.scenario.name
    tty = sys.stderr.isatty()
    started: list[bool] = []  # filled when run_sweep reports its start
    if "auto" in spec.eps:  # resolved before the first run, about 0.5 s per pair: say why nothing runs yet
        pairs = len(set(spec.gain)) * len(set(spec.basis))
        print(f'sweep {name}: eps = "auto": predicting the largest eps of {pairs} gain/basis '
              f'pair{"s" if pairs > 1 else ""} (sweep.csv records each run\'s eps)', file=sys.stderr)

    def progress(done: int, n: int) -> None:
        if done == 0:  # the sweep has started: its checks passed and the directory is ours
            started.append(True)
            print(f"sweep {name}: {total} runs -> {csv_path}", file=sys.stderr)
            return
        if tty or done == n:
            sys.stderr.write(f"\rsweep {name}: {done}/{n} runs" + ("\n" if done == n else ""))
            sys.stderr.flush()

    stopped: SweepInterrupted | SweepIncomplete | None = None
    # on a Dask cluster the sweep says in its own lines what it waits for; Dask's log lines and
    # the tracebacks of its cancelled callbacks would only bury them
    quiet = quiet_dask_logging() if args.scheduler is not None else contextlib.nullcontext()
    try:
        with quiet, open_executor(args.workers, args.scheduler, allow_remote=args.allow_remote_scheduler,
                                  warn=_warn) as ex:
            # the default pool is started only when the first run says it pays; --workers N is honoured
            adaptive = args.workers is None and args.scheduler is None
            rows = run_sweep(spec, executor=ex, out=out, progress=progress, keep_rows=total <= REPORT_ROWS,
                             serial_when_short=adaptive, note=lambda line: print(f"sweep {name}: {line}",
                                                                                  file=sys.stderr))
    except (SweepInterrupted, SweepIncomplete) as exc:
        stopped, rows = exc, exc.rows
    except KeyboardInterrupt:
        # before the start (run_sweep begins sweep.csv and reports its start as one step), sweep.csv
        # is not begun; after it (a second Ctrl-C while sweep.csv was put in index order, or while
        # the executor closed) the file says what is kept, if it is still there
        if not started:
            sys.stderr.write("\ninterrupted before the first run: nothing written\n")
        elif csv_path.is_file():
            sys.stderr.write(f"\ninterrupted: {csv_path} keeps the completed runs, perhaps in completion order; "
                             "sweep.md and sweep.png not written\n")
        else:
            sys.stderr.write(f"\ninterrupted: {csv_path} is not there (removed while the sweep ran?): no row is "
                             "kept; sweep.md and sweep.png not written\n")
        return EXIT_SIGINT
    if stopped is not None and tty:
        sys.stderr.write("\n")  # end the progress line
    if isinstance(stopped, SweepInterrupted):
        dropped, lost = stopped.dropped, stopped.lost
        sys.stderr.write(f"interrupted: {stopped.completed} of {total} runs completed, kept in {csv_path}"
                         + (f"; {len(dropped)} under way dropped, not written (index {_shown(dropped)})"
                            if dropped else "")
                         + (f"; {len(lost)} lost before the interrupt, not written (index {_shown(lost)})"
                            if lost else "")
                         + "\n")
    code = EXIT_OK if stopped is None else EXIT_INCOMPLETE if isinstance(stopped, SweepIncomplete) else EXIT_SIGINT
    if total > REPORT_ROWS:
        print(f"wrote {csv_path}; sweep.md and sweep.png not written: {total} runs, over the report limit of "
              f"{REPORT_ROWS}")
    elif not rows:
        print(f"wrote {csv_path} (no run completed: the header only); sweep.md and sweep.png not written")
    else:
        note = None
        if stopped is not None:
            why = "interrupted" if isinstance(stopped, SweepInterrupted) else stopped.reason
            note = f"Incomplete sweep ({why}): {len(rows)} of {total} runs; the table has the completed runs only."
        try:
            table = format_markdown(rows, note=note)
            print(table, end="")
            atomic_write_bytes(out / "sweep.md", table.encode())
            plot_sweep(rows, out / "sweep.png", title=f"{name}: measured rate per cycle (× = diverged)")
        except KeyboardInterrupt:
            written = [p.name for p in (out / "sweep.md", out / "sweep.png") if p.is_file()]
            missing = [n for n in ("sweep.md", "sweep.png") if n not in written]
            sys.stderr.write(f"interrupted: {csv_path} is written" + "".join(f", {out / n}" for n in written)
                             + (f"; {' and '.join(missing)} not" if missing else " too") + "\n")
            return EXIT_SIGINT
        print(f"wrote {csv_path}, {out / 'sweep.md'} and {out / 'sweep.png'}"
              + (f" ({len(rows)} of {total} runs completed)" if stopped is not None else ""))
    if isinstance(stopped, SweepIncomplete):
        sys.stderr.write(f"error: sweep: {stopped}\n")
    return code


def _shown(indices: list[int], most: int = 8) -> str:
    """The first ``most`` run indices, comma-separated, "…" after them when there are more."""
    return ", ".join(map(str, indices[:most])) + (", …" if len(indices) > most else "")


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Register check, bases, region and sweep on the ``cyclic-arm`` subparsers."""

    def executor_opts(p: argparse.ArgumentParser) -> None:
        p.add_argument("--workers", type=_positive_int, help="local worker processes (default: CPUs; 1 = serial)")
        p.add_argument("--scheduler", help="run on a Dask cluster: address of its scheduler, tcp://HOST:PORT or "
                       "tls://HOST:PORT (certificates from Dask's config); loopback only, unless "
                       "--allow-remote-scheduler")
        p.add_argument("--allow-remote-scheduler", action="store_true",
                       help="accept a --scheduler on another machine: it and its workers run code from this process "
                       "and send back pickles it loads, so they must be trusted (prefer tls://)")

    chk = sub.add_parser("check", help="check the slow plan against the URDF limits (no simulation)")
    chk.add_argument("scenario", help="scenario TOML file")
    chk.add_argument("--samples", type=_samples, default=400, help="samples per interval (default 400)")
    chk.add_argument("--out", help="directory for plan.csv (joint trajectories and torques)")

    bas = sub.add_parser("bases", help="compare control bases: slow-solution indices and measured rate")
    bas.add_argument("scenario", help="scenario TOML file")
    bas.add_argument("--bases", default="poly3,min-energy,legendre:3,legendre:5", help="comma-separated names")
    bas.add_argument("--out", help="directory for bases.md")
    executor_opts(bas)

    reg = sub.add_parser("region", help="Lyapunov function of the slow loop and sampled region of convergence")
    reg.add_argument("scenario", help="scenario TOML file")
    reg.add_argument("--levels", type=_positive_int, default=6, help="level sets (default 6)")
    reg.add_argument("--samples", type=_positive_int, default=8, help="initial errors per level (default 8)")
    reg.add_argument("--max-radius", type=_positive_float, default=2.0, help="extent of the largest level [rad]")
    reg.add_argument("--cycles", type=_positive_int, default=25, help="cycles per simulation (default 25)")
    reg.add_argument("--seed", type=int, default=0, help="seed of the sampled directions")
    reg.add_argument("--out", help="directory for region.txt")
    executor_opts(reg)

    swp = sub.add_parser("sweep", help="sweep a scenario over eps, gain, basis and disturbance amplitude")
    swp.add_argument("sweep", help="sweep TOML file: a scenario plus a [sweep] table of lists")
    swp.add_argument("--out", default=".", help="directory for sweep.csv, sweep.md and sweep.png (default .)")
    executor_opts(swp)
