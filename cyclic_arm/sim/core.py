r"""The cycle core: the interval state machine every run and every servo goes through.

plan → (the plant runs the interval, or the user's loop ticks through it) → record → observe
→ divergence after each cycle → :class:`~cyclic_arm.results.Results`. :class:`CycleCore` holds
that sequence once: the whole-run loop (:func:`~.loop.run_cycles`, interval by interval) and
the servos (:class:`~.servo.Servo`, tick by tick, on a simulated engine or on hardware) call
it at the same points, so the divergence rule, the per-cycle log, the block columns and the
assembly of the Results exist once. :class:`Violations` is the one limit bookkeeping and
:class:`Recorder` the one capped recording of a trajectory; a core given ``max_cycles`` caps
its per-cycle record the same way (a servo on hardware runs for as long as its loop does).

:func:`keep_results` hands a caller the Results as soon as they exist, so an interrupt in the
work that follows a run (its analysis) does not lose them. :func:`interval_progress` hands it
the end of every interval, so a caller can say how far a long cycle has come (output only:
nothing the run computes depends on it).
"""

from __future__ import annotations

import contextlib
import contextvars
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..checks import count, positive_number
from ..errors import ConfigError
from ..results import Results, Trajectory
from .budget import format_bytes, limits
from .inplace import Within

__all__ = ["CycleCore", "CycleLog", "DivergenceRule", "Recorder", "Violations", "cycle_record_cap", "interval_progress",
           "keep_results", "record_cap", "run_meta"]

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


#: The callback :func:`interval_progress` opened in this context, or None outside it.
_INTERVAL: contextvars.ContextVar[Callable[[int, int, int], None] | None] = contextvars.ContextVar(
    "cyclic_arm_interval_progress", default=None)


@contextlib.contextmanager
def interval_progress(callback: Callable[[int, int, int], None]) -> Iterator[None]:
    """Call ``callback(h, k, r)`` at the end of interval k (0-based) of cycle h of every run inside the block.

    ``r`` is the number of intervals of a cycle. The per-cycle ``progress`` of
    :class:`~.options.RunOptions` says nothing while a long cycle runs (a cycle of 200 points
    on a tick plant can take minutes); this says it between its intervals, on every plant,
    since every plant records each interval through :meth:`CycleCore.record`. Like
    :func:`keep_results` it is per context (thread or task), and it only observes the run.
    """
    token = _INTERVAL.set(callback)
    try:
        yield
    finally:
        _INTERVAL.reset(token)


def record_cap() -> int:
    """Bytes the recorded trajectory samples of one run may take: a quarter of the memory budget.

    Assembling the trajectory from its parts copies it once, so the parts and their copy take
    at most half the budget, which is what the run's estimate counts for them
    (:func:`~cyclic_arm.sim.budget.estimate`): a long recording is cut, never refused.
    """
    return limits()[0] // 4


#: Bytes one cycle's arrays take beyond their doubles (four numpy headers and their list slots), roughly.
_CYCLE_OVERHEAD = 4 * 120


def cycle_record_cap(r: int, nz: int, n: int, p: int) -> int:
    """Cycles whose record (states, torques, controls, true errors) fits in a quarter of the memory budget.

    The record is copied once when the Results are assembled, so the record and its copy take
    at most half the budget; the other half is the recorded trajectory's (:func:`record_cap`).
    At the default budget of 2 GiB that is about 300 000 cycles of the panda (r = 3).

    Args:
        r: points per cycle.
        nz: columns of the slow state.
        n: joints.
        p: control parameters per interval.
    """
    per_cycle = r * (nz + n + p + 1) * 8 + _CYCLE_OVERHEAD
    return max(1, limits()[0] // 4 // per_cycle)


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
    r"""When a run stops as diverged; one rule for the free and the constrained arm, on every plant.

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
            positive_number(getattr(self, name), f"simulation.divergence_{name}")
        fld = "simulation.divergence_patience"
        if isinstance(self.patience, (float, np.floating)):  # a whole float is no count of cycles
            raise ConfigError(f"must be a positive integer, got {self.patience!r}", field=fld)
        count(self.patience, fld)


@dataclass
class _Watch:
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
class CycleLog:
    """Per-cycle storage of a run that grows with the cycles completed."""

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


class Violations:
    """The largest excess over the position [rad], velocity [rad/s] and effort [N m] limits of a run.

    :meth:`update` is called once per tick by the tick loops, so it does no reduction and
    allocates nothing while the run stays within the excesses seen so far (the usual case): it
    forms the four excess vectors in buffers of its own and compares them with the worst ones
    in one pass. Only a stretch that beats a worst excess (or holds a NaN) takes the reductions.
    """

    def __init__(self, lower: np.ndarray, upper: np.ndarray, velocity: np.ndarray, effort: np.ndarray) -> None:
        self.lower, self.upper, self.velocity, self.effort = lower, upper, velocity, effort
        self.worst = {"position": 0.0, "velocity": 0.0, "effort": 0.0}
        self._fast: tuple | None = None
        try:
            shapes = {np.shape(x) for x in (lower, upper, velocity, effort)}
        except (TypeError, ValueError):  # limits numpy cannot read as arrays: the general path only
            shapes = set()
        if len(shapes) == 1 and len(next(iter(shapes))) == 1:
            n = next(iter(shapes))[0]
            # rows: q_hi − upper, lower − q_lo, |q̇| − velocity, |f| − effort; each bounded by its kind's worst so far
            excess = np.zeros((4, n))
            self._bound = np.zeros((4, n))
            self._fast = (n, tuple(excess), Within(excess, -np.inf, self._bound),
                          tuple(np.asarray(x, float) for x in (upper, lower, velocity, effort)))

    def update(self, q_lo: np.ndarray, q_hi: np.ndarray, v_abs: np.ndarray, f_abs: np.ndarray) -> None:
        """Take the extremes q_lo, q_hi [rad], |q̇| [rad/s] and |f| [N m] of a stretch of the run."""
        fast = self._fast
        if fast is not None and _floats(fast[0], q_lo, q_hi, v_abs, f_abs):
            _n, rows, within, (upper, lower, velocity, effort) = fast
            np.subtract(q_hi, upper, out=rows[0])
            np.subtract(lower, q_lo, out=rows[1])
            np.subtract(v_abs, velocity, out=rows[2])
            np.subtract(f_abs, effort, out=rows[3])
            if within():  # every excess at most its kind's worst so far, none NaN: nothing changes
                return
        self._reduce(q_lo, q_hi, v_abs, f_abs)

    def _reduce(self, q_lo: np.ndarray, q_hi: np.ndarray, v_abs: np.ndarray, f_abs: np.ndarray) -> None:
        """The reductions of :meth:`update` (a NaN in a stretch leaves its kind's worst as it was)."""
        worst = self.worst
        excess = np.maximum(q_hi - self.upper, self.lower - q_lo)
        worst["position"] = max(worst["position"], float(np.max(excess)), 0.0)
        worst["velocity"] = max(worst["velocity"], float(np.max(v_abs - self.velocity, initial=0.0)))
        worst["effort"] = max(worst["effort"], float(np.max(f_abs - self.effort, initial=0.0)))
        if self._fast is not None:
            bound = self._bound
            bound[0:2] = worst["position"]
            bound[2] = worst["velocity"]
            bound[3] = worst["effort"]


def _floats(n: int, *arrays: Any) -> bool:
    """Whether every one of ``arrays`` is an (n,) float64 numpy array (what the buffers of :class:`Violations` take)."""
    for a in arrays:  # ndim and len, not shape: reading a shape makes a tuple
        if type(a) is not np.ndarray or a.dtype is not _F64 or a.ndim != 1 or len(a) != n:
            return False
    return True


_F64 = np.dtype(np.float64)


class Recorder:
    """The recorded trajectory's parts, capped at :func:`record_cap` bytes; past the cap the run goes on unrecorded."""

    def __init__(self, on: bool) -> None:
        self.on = self.recording = bool(on)
        self.cap = record_cap() if on else 0
        self.parts: list[tuple[np.ndarray, ...]] = []
        self.size = 0
        self.note: str | None = None

    def add(self, part: tuple[np.ndarray, ...] | None, t: float) -> None:
        """Keep ``part`` (arrays of samples, the first being their times [s]) unless it passes the cap at ``t`` [s]."""
        if part is None or not self.recording:
            return
        size = sum(a.nbytes for a in part)
        if self.size + size <= self.cap:
            self.parts.append(part)
            self.size += size
            return
        self.recording = False
        self.note = (f"truncated at t = {t:.6g} s: {format_bytes(self.size)} of samples were kept, the cap of "
                     f"a quarter of the memory budget is {format_bytes(self.cap)} (set CYCLIC_ARM_MAX_MEMORY "
                     "[bytes] to raise it, or raise record_every)")

    def trajectory(self, assemble: Callable[[list[tuple[np.ndarray, ...]]], Trajectory]) -> tuple[Trajectory | None,
                                                                                                 bool]:
        """The trajectory ``assemble`` makes of the parts, and whether an interrupt came while it did.

        Running out of memory, or an interrupt, while it is assembled drops the trajectory (said
        in :attr:`note`), never the cycles; the parts are freed either way.
        """
        if not (self.on and self.parts):
            return None, False
        traj, interrupted = None, False
        try:
            traj = assemble(self.parts)
        except MemoryError:
            self.note = f"not kept: assembling its {format_bytes(self.size)} of samples ran out of memory"
        except KeyboardInterrupt:
            interrupted, self.note = True, "not kept: interrupted while it was assembled"
        self.parts.clear()
        return traj, interrupted


class CycleCore:
    """The interval state machine of a cycle run: plan, record, observe, divergence, Results.

    Args:
        controller: a cycle controller (``plan``, ``observe``, ``reset``, ``targets``, ``basis``,
            ``cycle``, ``layout``).
        rule: the divergence rule.
        n: joints (the width of the torques).
        guard: called as ``guard(controller, h, k, z_start, w)`` before each interval; returns
            the w to send.
        max_cycles: the most cycles the per-cycle record keeps (None: all; a run whose cycles
            were budgeted before it started needs no cap). Past it, the cycles go on and the
            divergence rule still sees every one, but only the first ``max_cycles`` reach the
            Results, and their meta says so (``cycles_incomplete``), as :class:`Recorder` says it
            for a trajectory. The record then never holds more than ``max_cycles + 1`` cycles.

    Attributes:
        done: cycles completed. layout: the controller's error layout.
        note: why the record is incomplete, or None.
    """

    def __init__(self, controller, rule: DivergenceRule, n: int, *,
                 guard: Callable[[Any, int, int, np.ndarray, np.ndarray], np.ndarray] | None = None,
                 max_cycles: int | None = None) -> None:
        self.controller, self.rule, self.guard = controller, rule, guard
        self.layout = controller.layout
        self.targets = controller.targets
        self.r = len(controller.cycle.durations)
        self.log = CycleLog(self.r, self.targets.shape[1], n, controller.basis.size)
        self.max_cycles = None if max_cycles is None else count(max_cycles, "record_cycles")
        self._watch = _Watch(rule)
        self.done = 0

    @property
    def note(self) -> str | None:
        """Why the per-cycle record is incomplete (cycles run past ``max_cycles``), or None."""
        cap = self.max_cycles
        if cap is None or self.done <= cap:
            return None
        return (f"the per-cycle record keeps the first {cap} of the {self.done} cycles completed (its cap, "
                f"record_cycles); the later ones ran unrecorded, each still checked by the divergence rule")

    def _slot(self, h: int) -> int:
        """Where cycle h (0-based) is kept: its own place, or past the cap the spare place all later cycles reuse."""
        cap = self.max_cycles
        return h if cap is None or h < cap else cap

    def start(self, z0: np.ndarray) -> None:
        """Begin from the measured slow state z0 at t = 0."""
        self.controller.reset(z0)

    def plan(self, h: int, k: int, z: np.ndarray) -> np.ndarray:
        """w of interval k of cycle h (0-based) from the slow state z measured at its start."""
        if k == 0 and self._slot(h) == len(self.log.states):
            self.log.new_cycle()
        w = self.controller.plan(k, z)
        return w if self.guard is None else self.guard(self.controller, h, k, z, w)

    def record(self, h: int, k: int, z: np.ndarray, torque: np.ndarray, w: np.ndarray,
               true_error: float | None = None) -> None:
        """Log the end of interval k: z, the torque there [N m], the w applied and the true position error [rad]."""
        log, i = self.log, self._slot(h)
        log.states[i][k], log.torques[i][k], log.controls[i][k] = z, torque, w
        if true_error is not None:
            log.true_pos[i][k] = true_error
        tell = _INTERVAL.get()
        if tell is not None:
            tell(h, k, self.r)

    def observe(self, k: int, z: np.ndarray) -> None:
        """Feed the slow state measured at the end of interval k back to the controller."""
        self.controller.observe(k, z)

    def end_cycle(self, h: int) -> str | None:
        """Cycle h is complete: apply the divergence rule; the stop reason, or None to go on."""
        pos = self.layout.position_columns
        err = float(np.max(np.abs(self.log.states[self._slot(h)][:, pos] - self.targets[:, pos])))
        self.done = h + 1
        if self._watch.after_cycle(err):
            label, best = self.layout.position_label, self._watch.best
            return f"{label} error {err:.3g} rad in cycle {h + 1} (best so far {best:.3g})"
        return None

    def results(self, *, robot: str, diverged: bool, interrupted: bool, stop_reason: str | None,
                limit_violation: dict[str, float], wall_time_s: float, steps: int, meta: dict[str, Any],
                trajectory: Trajectory | None = None, joint_points: np.ndarray | None = None) -> Results:
        """The Results of the completed (recorded) cycles; they are also handed to an open :func:`keep_results`."""
        done = self.done if self.max_cycles is None else min(self.done, self.max_cycles)
        states, torques, controls, true_pos = self.log.arrays(done)
        layout = self.layout
        if self.note is not None:
            meta = {**meta, "cycles_incomplete": self.note}
        dev = np.abs(states - self.targets[None]) if done else np.zeros((0, self.r, self.targets.shape[1]))
        errors = {b: dev[:, :, layout.block_columns[b]].max(axis=2) for b in layout.blocks}
        res = Results(
            robot=robot, nv=self.log.n, r=self.r, blocks=layout.blocks, errors=errors, states=states,
            targets=self.targets, torques=torques, controls=controls,
            true_position=true_pos if layout.true_position else None,
            diverged=diverged, interrupted=interrupted, stop_reason=stop_reason, limit_violation=limit_violation,
            wall_time_s=wall_time_s, steps=steps, meta=meta, trajectory=trajectory,
            durations=np.asarray(self.controller.cycle.durations, float),
            joint_points=None if joint_points is None else np.asarray(joint_points, float),
        )
        kept = _KEPT.get()
        if kept is not None:
            kept.append(res)
        return res
