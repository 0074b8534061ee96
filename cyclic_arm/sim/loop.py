r"""The run loop shared by every simulation: controller + inner loop + plant, interval by interval.

At the start of interval k of cycle h the loop asks the controller for w (and lets an
optional guard change it); a :class:`ClosedLoop` (the inner loop closed around a plant)
runs the interval and reports the measured slow state z at its end; the loop records it,
feeds it back (``observe``), keeps the limit bookkeeping, applies the one divergence rule
(:class:`DivergenceRule`) after each cycle, and assembles the :class:`~cyclic_arm.results.Results`.
The loop decides nothing about the law, and a closed loop never knows which law drives it.

Interrupts: Ctrl-C (or SIGTERM, which the CLI turns into the same exception) inside the
cycles stops the run and keeps the completed cycles. One during the assembly of the recorded
trajectory drops the trajectory, not the cycles; so does running out of memory there. The
recording itself is capped (:func:`record_cap`), and :func:`keep_results` hands a caller the
Results as soon as they exist, so an interrupt in the work that follows a run (its analysis)
does not lose them either.
"""

from __future__ import annotations

import contextlib
import contextvars
import math
import time
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import ConfigError, SimulationError
from ..results import Results, Trajectory
from .budget import format_bytes, limits

__all__ = [
    "ClosedLoop",
    "CycleLog",
    "DivergenceRule",
    "IntervalReport",
    "RunStopped",
    "interval_steps",
    "keep_results",
    "record_cap",
    "run_cycles",
    "run_meta",
]

#: The list :func:`keep_results` opened in this context, or None outside it.
_KEPT: contextvars.ContextVar[list[Results] | None] = contextvars.ContextVar("cyclic_arm_kept_results", default=None)


@contextlib.contextmanager
def keep_results() -> Iterator[list[Results]]:
    """Collect, in a list, the Results of every run assembled inside the block, as soon as they exist.

    A caller that does more work after a run inside one call (``run_scenario`` computes the
    slow radius and fills ``meta``) still holds the run's Results when an interrupt ends that
    work early: the same object the run returned, with whatever the work had added to it.
    The collection is per context (thread or task), so concurrent runs never see each other's.
    """
    kept: list[Results] = []
    token = _KEPT.set(kept)
    try:
        yield kept
    finally:
        _KEPT.reset(token)


def record_cap() -> int:
    """Bytes the recorded trajectory samples of one run may take: half the memory budget.

    Assembling the trajectory from its per-interval parts copies it once, so a cap of half
    the budget keeps the parts and their copy within it.
    """
    return limits()[0] // 2


def _nbytes(parts: list[tuple[np.ndarray, ...]]) -> int:
    """Bytes held by the recorded parts [B]."""
    return sum(a.nbytes for part in parts for a in part)


def positive_number(val: Any, fld: str) -> float:
    """``val`` as a finite float > 0; ConfigError naming ``fld`` for a string, a bool or a bad value."""
    if isinstance(val, (bool, np.bool_)) or not isinstance(val, (int, float, np.integer, np.floating)):
        raise ConfigError(f"must be a number, got {type(val).__name__} {val!r}", field=fld)
    if not (math.isfinite(val) and val > 0):
        raise ConfigError(f"must be a finite number > 0, got {val!r}", field=fld)
    return float(val)


def check_record_every(val: Any) -> int:
    """The decimation of the recorded trajectory, a positive integer [steps]."""
    if isinstance(val, (bool, np.bool_)) or not isinstance(val, (int, np.integer)) or val < 1:
        raise ConfigError(f"must be a positive integer [steps], got {val!r}", field="record_every")
    return int(val)


def check_type(val: Any, kind: type | tuple[type, ...], fld: str, *, optional: bool = False) -> None:
    """Refuse ``val`` unless it is a ``kind`` (or None when ``optional``), naming ``fld``."""
    if optional and val is None:
        return
    if not isinstance(val, kind):
        names = " or ".join(k.__name__ for k in (kind if isinstance(kind, tuple) else (kind,)))
        raise ConfigError(f"must be a {names}{' or None' if optional else ''}, got {type(val).__name__}",
                          field=fld)


def interval_steps(durations: np.ndarray, dt: float) -> list[int]:
    """Steps per interval; refuses dt ≤ 0, dt > min δ, or dt not dividing every δ."""
    if isinstance(dt, (bool, np.bool_)) or not isinstance(dt, (int, float, np.integer, np.floating)):
        raise ConfigError(f"dt must be a number [s], got {type(dt).__name__} {dt!r}", field="simulation.dt")
    if not (np.isfinite(dt) and dt > 0):
        raise ConfigError(f"dt must be finite and > 0 s, got {dt}", field="simulation.dt")
    if dt > float(np.min(durations)):
        raise ConfigError(
            f"dt = {dt:g} s is larger than the shortest interval δ = {np.min(durations):g} s",
            field="simulation.dt",
        )
    steps = []
    for d in durations:
        ns = round(d / dt)
        if abs(ns * dt - d) > 1e-9 * max(1.0, d):
            raise ConfigError(f"dt = {dt:g} s must divide every duration (δ = {d:g} s)", field="simulation.dt")
        steps.append(ns)
    return steps


def check_cycles(cycles: float) -> int:
    """``cycles`` as a positive integer (ConfigError otherwise)."""
    if (isinstance(cycles, (bool, np.bool_)) or not isinstance(cycles, (int, float, np.integer, np.floating))
            or not math.isfinite(cycles) or int(cycles) != cycles or cycles < 1):
        raise ConfigError(f"cycles must be a positive integer, got {cycles}", field="simulation.cycles")
    return int(cycles)


def start_configuration(q0: np.ndarray | None, offset: np.ndarray | None, last_point: np.ndarray) -> np.ndarray:
    """q0, or the last point plus ``offset`` [rad] (both checked: n finite values)."""
    n = last_point.size
    if q0 is None:
        try:
            off = np.zeros(n) if offset is None else np.asarray(offset, float)
        except (TypeError, ValueError):
            raise ConfigError(f"must be {n} finite values [rad], got {offset!r}",
                              field="simulation.initial_offset") from None
        if off.shape != (n,) or not np.all(np.isfinite(off)):
            raise ConfigError(f"must be {n} finite values [rad]", field="simulation.initial_offset")
        q0 = last_point + off
    try:
        q = np.array(q0, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"q0 must be {n} finite values [rad], got {q0!r}", field="simulation.q0") from None
    if q.shape != (n,) or not np.all(np.isfinite(q)):
        raise ConfigError(f"q0 must be {n} finite values [rad]", field="simulation.q0")
    return q


def run_meta(controller, *, eps: float, dt: float, inner_loop: str) -> dict[str, object]:
    """The controller and integration facts every run records in ``Results.meta``."""
    gain = controller.gain
    return {
        "eps": eps,
        "gain": gain if np.ndim(gain) == 0 else np.asarray(gain).tolist(),
        "law": controller.law_name,
        "basis": controller.basis.name,
        "dt": dt,
        "inner_loop": inner_loop,
    }


@dataclass(frozen=True)
class DivergenceRule:
    r"""When a run stops as diverged; one rule for the free and the constrained arm.

    After each cycle, with e_h the cycle's largest position error (q for a free arm, ζ on a
    surface) [rad] and e* the smallest e so far, the run stops when e_h is not finite, when
    e_h > ``bound``, or when e_h > ``growth``·e* and e_h > ``floor`` for ``patience`` cycles
    in a row (the errors keep growing; a single transient overshoot is tolerated). A
    non-finite state inside an interval stops the run at once.

    Attributes:
        bound: largest admissible position error [rad].
        growth: factor over the best cycle that counts as growing [1].
        patience: growing cycles in a row that stop the run.
        floor: errors below this never count as growing [rad].
    """

    bound: float = 50.0
    growth: float = 10.0
    patience: int = 3
    floor: float = 0.1

    def __post_init__(self) -> None:
        for name in ("bound", "growth", "floor"):
            val = getattr(self, name)
            if isinstance(val, bool) or not isinstance(val, (int, float)) or not (math.isfinite(val) and val > 0):
                raise ConfigError(f"must be a finite number > 0, got {val!r}",
                                  field=f"simulation.divergence_{name}")
        if isinstance(self.patience, bool) or not isinstance(self.patience, int) or self.patience < 1:
            raise ConfigError(f"must be a positive integer, got {self.patience!r}",
                              field="simulation.divergence_patience")


@dataclass
class Watch:
    """The state of a :class:`DivergenceRule` during one run."""

    rule: DivergenceRule
    best: float = np.inf
    growing: int = 0

    def after_cycle(self, err: float) -> bool:
        rule = self.rule
        self.best = min(self.best, err)
        self.growing = self.growing + 1 if (err > rule.growth * self.best and err > rule.floor) else 0
        return err > rule.bound or self.growing >= rule.patience or not np.isfinite(err)


@dataclass
class IntervalReport:
    """What a closed loop reports at the end of an interval.

    Attributes:
        z: the measured slow state at the interval end.
        torque: the motor torque f at the interval end [N m], (n,).
        q_lo, q_hi: smallest and largest joint positions over the interval, its start included [rad].
        v_abs: largest |q̇| per joint [rad/s]; f_abs: largest |f| per joint [N m].
        true_error: max |q − q_k^d| of the true joint positions [rad] (free arm), or None.
        samples: the recorded trajectory part, or None.
        stop: why the run must stop now (checked after the interval is recorded), or None.
    """

    z: np.ndarray
    torque: np.ndarray
    q_lo: np.ndarray
    q_hi: np.ndarray
    v_abs: np.ndarray
    f_abs: np.ndarray
    true_error: float | None = None
    samples: tuple[np.ndarray, ...] | None = None
    stop: str | None = None


class RunStopped(SimulationError):
    """Raised by a closed loop inside an interval when the run cannot go on (it counts as diverged)."""


class ClosedLoop(ABC):
    """An inner loop closed around a plant, advanced one interval at a time by :func:`run_cycles`.

    Attributes:
        n: joints. blocks: names of the error blocks. block_columns: block -> columns of z.
        position_columns: the columns of z the divergence rule reads (q, or ζ on a surface).
        position_label: their name in the stop reason ("position", "ζ").
        true_position: whether the reports carry the error of the true joint positions.
        step_name: the step loop that integrates the plant (``meta["step"]``).
    """

    n: int
    blocks: tuple[str, ...]
    block_columns: dict[str, slice]
    position_columns: slice
    position_label: str = "position"
    true_position: bool = False
    step_name: str

    @abstractmethod
    def start(self) -> np.ndarray:
        """Put the plant in its initial state; return the measured slow state at t = 0."""

    @abstractmethod
    def interval(self, h: int, k: int, w: np.ndarray, t0: float, step0: int, record: bool) -> IntervalReport:
        """Run interval k of cycle h (0-based) from time t0 [s] with the control parameters w.

        Raises:
            RunStopped: the plant cannot go on (e.g. the arm left the chart's domain).
        """

    @abstractmethod
    def trajectory(self, parts: list[tuple[np.ndarray, ...]]) -> Trajectory:
        """The recorded trajectory from the intervals' ``samples``."""

    def meta(self) -> dict[str, Any]:
        """Facts of the plant for ``Results.meta`` (after the run)."""
        return {}


@dataclass
class CycleLog:
    """Per-cycle storage of a run that grows with the cycles completed, and its Results."""

    r: int
    nz: int
    n: int
    p: int
    states: list[np.ndarray] = field(default_factory=list)
    torques: list[np.ndarray] = field(default_factory=list)
    controls: list[np.ndarray] = field(default_factory=list)
    true_pos: list[np.ndarray] = field(default_factory=list)

    def new_cycle(self) -> None:
        """Room for one more cycle."""
        self.states.append(np.zeros((self.r, self.nz)))
        self.torques.append(np.zeros((self.r, self.n)))
        self.controls.append(np.zeros((self.r, self.p)))
        self.true_pos.append(np.zeros(self.r))

    def arrays(self, done: int) -> tuple[np.ndarray, ...]:
        """States, torques, controls and true position errors of the first ``done`` cycles."""
        def stack(parts: list[np.ndarray], shape: tuple[int, ...]) -> np.ndarray:
            return np.array(parts[:done]) if done else np.zeros((0, *shape))

        return (stack(self.states, (self.r, self.nz)), stack(self.torques, (self.r, self.n)),
                stack(self.controls, (self.r, self.p)), stack(self.true_pos, (self.r,)))

    def results(self, done: int, *, targets: np.ndarray, blocks: tuple[str, ...], block_columns: dict[str, slice],
                true_position: bool, **fields: Any) -> Results:
        """The Results of the first ``done`` cycles; ``fields`` are the other fields of Results.

        The Results are also handed to an open :func:`keep_results`.
        """
        states, torques, controls, true_pos = self.arrays(done)
        dev = np.abs(states - targets[None]) if done else np.zeros((0, self.r, self.nz))
        errors = {b: dev[:, :, block_columns[b]].max(axis=2) for b in blocks}
        res = Results(
            nv=self.n,
            r=self.r,
            blocks=blocks,
            errors=errors,
            states=states,
            targets=targets,
            torques=torques,
            controls=controls,
            true_position=true_pos if true_position else None,
            **fields,
        )
        kept = _KEPT.get()
        if kept is not None:
            kept.append(res)
        return res


def run_cycles(
    controller,
    plant: ClosedLoop,
    *,
    cycles: int,
    steps: list[int],
    dt: float,
    robot_name: str,
    limits: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    divergence: DivergenceRule,
    record: bool = False,
    guard: Callable[[Any, int, int, np.ndarray, np.ndarray], np.ndarray] | None = None,
    progress: Callable[[int, int], None] | None = None,
    meta: dict[str, Any] | None = None,
    joint_points: np.ndarray | None = None,
) -> Results:
    """Run ``cycles`` cycles of ``controller`` on ``plant`` and return the Results.

    Args:
        controller: a cycle controller (``plan``, ``observe``, ``reset``, ``targets``, ``basis``,
            ``cycle``).
        plant: the inner loop closed around the plant.
        cycles: number of cycles.
        steps: steps per interval.
        dt: step [s].
        robot_name: for the Results.
        limits: (lower, upper) position [rad], velocity [rad/s] and effort [N m] limits.
        divergence: the divergence rule.
        record: keep the plant's trajectory samples.
        guard: called as ``guard(controller, h, k, z_start, w)`` before each interval; returns
            the w to send.
        progress: called as ``progress(done, cycles)`` after each cycle.
        meta: controller and integration facts for ``Results.meta``.
        joint_points: the cycle's joint points q_k^d (r, n) [rad] (projected on a surface).

    Returns:
        Results for the completed cycles (a diverged or interrupted run keeps what it completed).
    """
    cycle = controller.cycle
    r, durations = cycle.r, np.asarray(cycle.durations, float)
    targets = controller.targets
    nz = targets.shape[1]
    lower, upper, vlim, elim = limits
    store = CycleLog(r, nz, plant.n, controller.basis.size)
    viol = {"position": 0.0, "velocity": 0.0, "effort": 0.0}
    parts: list[tuple[np.ndarray, ...]] = []
    cap = record_cap() if record else 0
    recorded, recording, traj_note = 0, record, None
    watch = Watch(divergence)
    diverged, interrupted, reason = False, False, None
    done, t_now, step_count = 0, 0.0, 0
    pos = plant.position_columns
    z = plant.start()
    controller.reset(z)
    wall0 = time.perf_counter()
    try:
        with np.errstate(all="ignore"):
            for h in range(cycles):
                store.new_cycle()
                for k in range(r):
                    w = controller.plan(k, z)
                    if guard is not None:
                        w = guard(controller, h, k, z, w)
                    rep = plant.interval(h, k, w, t_now, step_count, recording)
                    if rep.samples is not None:
                        size = sum(a.nbytes for a in rep.samples)
                        if recorded + size <= cap:
                            parts.append(rep.samples)
                            recorded += size
                        else:  # the rest of the run is not recorded; the cycles go on
                            recording = False
                            traj_note = (
                                f"truncated at t = {t_now:.6g} s: {format_bytes(recorded)} of samples "
                                f"were kept, the cap of half the memory budget is {format_bytes(cap)} "
                                "(set CYCLIC_ARM_MAX_MEMORY [bytes] to raise it, or raise record_every)"
                            )
                    t_now += float(durations[k])
                    step_count += steps[k]
                    z = rep.z
                    store.states[h][k] = z
                    store.torques[h][k] = rep.torque
                    store.controls[h][k] = w
                    if rep.true_error is not None:
                        store.true_pos[h][k] = rep.true_error
                    excess = np.maximum(rep.q_hi - upper, lower - rep.q_lo)
                    viol["position"] = max(viol["position"], float(np.max(excess)))
                    viol["velocity"] = max(viol["velocity"], float(np.max(rep.v_abs - vlim, initial=0.0)))
                    viol["effort"] = max(viol["effort"], float(np.max(rep.f_abs - elim, initial=0.0)))
                    viol["position"] = max(viol["position"], 0.0)
                    if rep.stop is not None:
                        diverged, reason = True, rep.stop
                        break
                    controller.observe(k, z)
                if diverged:
                    break
                err = float(np.max(np.abs(store.states[h][:, pos] - targets[:, pos])))
                if watch.after_cycle(err):
                    diverged = True
                    reason = (f"{plant.position_label} error {err:.3g} rad in cycle {h + 1} "
                              f"(best so far {watch.best:.3g})")
                done = h + 1
                if progress is not None:
                    progress(done, cycles)
                if diverged:
                    break
    except KeyboardInterrupt:
        interrupted, reason = True, "interrupted"
    except RunStopped as exc:
        diverged, reason = True, exc.message
    wall = time.perf_counter() - wall0

    # What follows must not lose the completed cycles: an interrupt or a MemoryError while the
    # trajectory is assembled drops the trajectory (said in meta), and an interrupt while the
    # per-cycle arrays are stacked (milliseconds) is taken as the run's interrupt.
    trajectory = None
    if record and parts:
        size = _nbytes(parts)
        try:
            trajectory = plant.trajectory(parts)
        except MemoryError:
            traj_note = f"not kept: assembling its {format_bytes(size)} of samples ran out of memory"
        except KeyboardInterrupt:
            interrupted, reason = True, reason if interrupted else "interrupted while the trajectory was assembled"
            traj_note = "not kept: interrupted while it was assembled"
        parts.clear()  # the samples are in the trajectory now, or dropped: free them before the Results
    info = {**(meta or {}), **plant.meta(), "step": plant.step_name}
    if traj_note is not None:
        info["trajectory_incomplete"] = traj_note
    fields: dict[str, Any] = {
        "targets": targets,
        "blocks": plant.blocks,
        "block_columns": plant.block_columns,
        "true_position": plant.true_position,
        "robot": robot_name,
        "diverged": diverged,
        "limit_violation": viol,
        "wall_time_s": wall,
        "steps": step_count,
        "meta": info,
        "trajectory": trajectory,
        "durations": durations,
        "joint_points": None if joint_points is None else np.asarray(joint_points, float),
    }
    try:
        return store.results(done, interrupted=interrupted, stop_reason=reason, **fields)
    except KeyboardInterrupt:  # stacking takes milliseconds: this is the run's interrupt, and it is done again
        return store.results(done, interrupted=True, stop_reason=reason if interrupted else "interrupted", **fields)
