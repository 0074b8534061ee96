r"""The per-tick API: the cycle controller and its inner loop, called by a user's servo loop.

A real arm's loop (ros2_control, libfranka, ur_rtde, a drive's SDK) calls *us* at its rate.
:class:`Servo` keeps the interval bookkeeping of the cycle itself:

* at the tick that starts interval k it plans w (``controller.plan``) from the slow state
  z measured at that tick and computes the interval's feed-forward b(t) on the nominal grid
  t_j = j·dt (``inner.feedforward``);
* at every tick it returns f = b(t + dt) − D q̇ (or b alone when the plant realises the
  velocity loop −D q̇ itself, as MuJoCo's implicit joint damping does), with b linearly
  interpolated for ticks off the grid, its motor torque saturated to the effort limits;
* at the tick that ends interval k it measures z = [q; q̇; q̈] with q̈ from the velocities of
  the last two ticks (or the caller's estimate) and feeds it back (``controller.observe``).

The feed-forward is taken at the end of the tick period, t + dt, as the simulators take the
time-dependent terms at t_{n+1}; so a plain loop of :meth:`Servo.torque` and semi-implicit
Euler steps reproduces :func:`cyclic_arm.simulate` (tested).

The interval bookkeeping (plan, record, observe, the divergence rule, the Results) is the
:class:`~.core.CycleCore` that our whole-run loop uses too: a user's loop and our simulator
run the same interval state machine.

A :class:`Watchdog` holds (keeps the last accepted feed-forward and the damping, so the arm
brakes to rest at the current point of the plan) or stops (zero torque) when the state is
non-finite, outside the position limits, the tick's time goes backwards or jumps, a force
reading is out of range, the commanded motor torque passes its trip bound (a factor over the
effort limit), or the errors grow (the :class:`~.core.DivergenceRule`).
:meth:`Watchdog.for_robot` takes the limits from the robot's model. Arguments of a wrong type
or shape are refused where they enter, each naming itself.

A tick within an interval allocates nothing but a few Python ints (tested with tracemalloc):
the readings are copied into buffers of the servo's own, every bound of the watchdog is tested
in one pass (:class:`~.inplace.Within`), and the feed-forward row is formed in place from row
views made once per interval length, when its first interval is planned. The tick that ends
an interval measures, plans and allocates. What the servo keeps is bounded: the
:class:`ServoLog` (rings of the last events) and the per-cycle record (the first
``record_cycles`` cycles, :class:`~.core.CycleCore`); the Results say when either was cut.
"""

from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..checks import count, finite_vector, is_number, nonnegative_number, positive_number
from ..errors import ConfigError, SimulationError
from ..inner import InnerLoop
from ..results import Results, Trajectory
from .core import CycleCore, DivergenceRule, cycle_record_cap, run_meta
from .inplace import RowViews, Within
from .run import interval_steps

__all__ = ["ABSURD", "EFFORT_TRIP", "LOG_EVENTS", "MAX_LOG_EVENTS", "Servo", "ServoEvent", "ServoLog", "Watchdog"]

#: The default factor over the effort limit at which a commanded motor torque trips the watchdog [1].
EFFORT_TRIP = 2.0
#: The default number of events :class:`ServoLog` keeps (the last ones; the counters count all).
LOG_EVENTS = 1000
#: The most events a log may keep: about 200 MB of events at about 200 B each.
MAX_LOG_EVENTS = 1_000_000
#: A magnitude no arm's reading [rad, rad/s, N] or torque [N m] reaches; beyond it one counts as non-finite.
ABSURD = 1e100
#: The largest float below :data:`ABSURD`: |x| < ABSURD is |x| ≤ _BELOW_ABSURD, an inclusive bound for :class:`Within`.
_BELOW_ABSURD = float(np.nextafter(ABSURD, 0.0))


@dataclass(frozen=True)
class ServoEvent:
    """Something the servo did or met at time ``t`` [s]: ``kind`` and a ``detail`` line."""

    t: float
    kind: str
    detail: str = ""


@dataclass
class ServoLog:
    """What the servo did, available at any time; its size does not grow with the ticks.

    The counters count every tick; the events and the boundary times are rings that keep the
    last ``max_events`` (a loop that misses every tick for a day keeps the last ones, not a
    day of them). The fault, at most one, is kept apart and never leaves the log.

    Attributes:
        max_events: how many of the last events and boundary times are kept.
        events: the last events: interval starts and ends, missed ticks, the fault.
        events_seen: events logged in all, kept or not.
        ticks: ticks served.
        saturated_ticks: ticks whose motor torque was clipped to the effort limits.
        missed_ticks: gaps longer than 1.5 dt between two ticks.
        max_gap: longest gap between two ticks [s].
        boundary_s: wall time of the last interval boundaries' work (measure, plan, feed-forward) [s].
        boundary_max: the longest of all of them [s].
        faults: why the watchdog acted (at most one entry: the first fault ends the plan).
    """

    max_events: int = LOG_EVENTS
    events: deque[ServoEvent] = field(init=False, repr=False)
    events_seen: int = 0
    ticks: int = 0
    saturated_ticks: int = 0
    missed_ticks: int = 0
    max_gap: float = 0.0
    boundary_s: deque[float] = field(init=False, repr=False)
    boundary_max: float = 0.0
    faults: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.max_events = count(self.max_events, "log_events", note=f"at most {MAX_LOG_EVENTS}")
        if self.max_events > MAX_LOG_EVENTS:
            raise ConfigError(f"must be at most {MAX_LOG_EVENTS} events (about 200 B each), got {self.max_events}",
                              field="log_events")
        self.events = deque(maxlen=self.max_events)
        self.boundary_s = deque(maxlen=self.max_events)

    def add(self, t: float, kind: str, detail: str = "") -> None:
        """Log an event at time ``t`` [s]; the oldest kept one leaves the ring when it is full."""
        self.events.append(ServoEvent(t, kind, detail))
        self.events_seen += 1
        if kind == "fault":
            self.faults.append(detail)

    def boundary(self, seconds: float) -> None:
        """Log the wall time [s] of one interval boundary's work."""
        self.boundary_s.append(seconds)
        if seconds > self.boundary_max:
            self.boundary_max = seconds

    def note(self) -> str | None:
        """Why the events kept are not all the events logged (the ring is full), or None."""
        if self.events_seen <= len(self.events):
            return None
        return (f"the log keeps the last {len(self.events)} of the {self.events_seen} events (its ring, "
                "log_events); the counters count them all")

    def summary(self) -> dict[str, Any]:
        """Counts for summary.json (the events themselves are not written)."""
        return {"ticks": self.ticks, "saturated_ticks": self.saturated_ticks, "missed_ticks": self.missed_ticks,
                "max_tick_gap_s": self.max_gap, "faults": list(self.faults), "boundary_max_s": self.boundary_max}


def _limit_vector(val: Any, fld: str, *, positive: bool) -> np.ndarray:
    """``val`` as a new read-only float array of one dimension or none, no NaN; entries > 0 when ``positive``."""
    if isinstance(val, (str, bytes, bool, np.bool_)):
        raise ConfigError(f"must be numbers, got {type(val).__name__} {val!r}", field=fld)
    try:
        out = np.array(val, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"must be numbers, got {val!r}", field=fld) from None
    if out.ndim > 1 or out.size == 0:
        raise ConfigError(f"must be one number or one per joint, got shape {out.shape}", field=fld)
    if np.isnan(out).any() or (positive and not np.all(out > 0)):
        raise ConfigError(f"must be {'> 0 (inf: no limit)' if positive else 'numbers, not NaN'}, got {out.tolist()}",
                          field=fld)
    out.setflags(write=False)
    return out


def _per_joint(limit: np.ndarray, n: int, fld: str) -> np.ndarray:
    """A watchdog's limit for n joints: one value for all, or one per joint."""
    if limit.ndim == 0:
        return np.full(n, float(limit))
    if limit.shape != (n,):
        raise ConfigError(f"must have one value per joint ({n}), got {limit.size}", field=fld)
    return limit.copy()


_F64 = np.dtype(np.float64)


def _time(t: Any) -> float:
    """A tick's time ``t`` as a float [s]; a non-number (a bool, a string, None) is a ConfigError."""
    if not is_number(t):
        raise ConfigError(f"must be a number [s], got {type(t).__name__} {t!r}", field="t")
    try:
        return float(t)
    except OverflowError:  # an int beyond a float's range
        raise ConfigError("must be a number of seconds within a float's range, got a larger int", field="t") from None


# numpy's reductions (all, any, isfinite().all()) cost about 1.5 µs each on arrays of a few
# joints, more than the rest of a tick's checks together; these do the same in a few hundred ns
# (the list they make is freed at once: nothing is kept per tick)

def _all(flags: np.ndarray) -> bool:
    """Whether every entry of a small bool array is set."""
    return all(flags.tolist())


def _any(flags: np.ndarray) -> bool:
    """Whether some entry of a small bool array is set."""
    return any(flags.tolist())


def _finite(x: np.ndarray) -> bool:
    """Whether every entry of ``x`` is finite and within ±:data:`ABSURD`.

    Beyond that no reading or torque of an arm is a measurement, and the arithmetic on it (D q̇,
    the plan) could overflow, which warns, before any check saw it: a loop run with
    ``warnings.simplefilter("error")`` would stop there. NaN fails both comparisons.
    """
    return all(-ABSURD < v < ABSURD for v in x.tolist())


def _clip(x: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> None:
    """Clip ``x`` to [lo, hi] in place with two ufuncs (``np.clip``'s wrapper allocated at every call, measured)."""
    np.minimum(x, hi, out=x)
    np.maximum(x, lo, out=x)


def _check_controller(controller: Any) -> None:
    """Refuse what is not a cycle controller: the servo calls its cycle, basis, plan, observe and reset."""
    cycle = getattr(controller, "cycle", None)
    if cycle is None or not all(hasattr(controller, name) for name in ("basis", "plan", "observe", "reset")) \
            or not all(hasattr(cycle, name) for name in ("n", "points", "durations")):
        raise ConfigError(f"must be a cycle controller (CyclicController), got {type(controller).__name__}",
                          field="controller")


@dataclass(frozen=True)
class Watchdog:
    """When a servo stops following the plan, and what it does then.

    The motor torque of a tick is the servo's output f, less D q̇ at the tick's q̇ when the plant
    closes the velocity loop (``damping_in_plant``): the torque the motor delivers. With an
    effort limit E, a tick whose motor torque is not finite or passes ``effort_trip``·E on any
    joint trips the watchdog before anything is saturated; otherwise the motor torque is
    saturated to ±E. :meth:`for_robot` takes the limits from a robot's model.

    Attributes:
        position_limits: (lower, upper) [rad], one per joint (±inf: none on that joint); beyond
            them the watchdog acts (None: not checked).
        effort_limit: E [N m], one per joint or one for all (inf: none on that joint); the motor
            torque is saturated to ±E (None: no saturation and no trip on the torque).
        limit_tolerance: how far beyond a position limit counts as outside [rad].
        on_fault: ``"hold"`` (last feed-forward and damping) or ``"stop"`` (zero torque).
        divergence: the divergence rule checked after each cycle.
        effort_trip: the factor ≥ 1 over E beyond which a commanded motor torque trips the
            watchdog [1] (None: saturate only, never trip).
        force_limit: the largest |χ| [N] a force reading may have (:class:`~.servo_hybrid.HybridServo`);
            a reading beyond it trips the watchdog (None: not checked; a non-finite one always trips).
    """

    position_limits: tuple[np.ndarray, np.ndarray] | None = None
    effort_limit: np.ndarray | None = None
    limit_tolerance: float = 1e-3
    on_fault: str = "hold"
    divergence: DivergenceRule = field(default_factory=DivergenceRule)
    effort_trip: float | None = EFFORT_TRIP
    force_limit: float | None = None

    def __post_init__(self) -> None:
        if self.on_fault not in ("hold", "stop"):
            raise ConfigError(f"must be 'hold' or 'stop', got {self.on_fault!r}", field="on_fault")
        if not isinstance(self.divergence, DivergenceRule):
            raise ConfigError(f"must be a DivergenceRule, got {type(self.divergence).__name__}", field="divergence")
        # the arrays are copied: a caller's later change to its own arrays must not move the limits
        if self.position_limits is not None:
            limits = self.position_limits
            if not isinstance(limits, (tuple, list)) or len(limits) != 2:
                raise ConfigError(f"must be a pair (lower, upper) [rad], got {type(limits).__name__}",
                                  field="position_limits")
            lower, upper = (_limit_vector(x, "position_limits", positive=False) for x in limits)
            if lower.shape != upper.shape:
                raise ConfigError(f"lower and upper differ in shape: {lower.shape} and {upper.shape}",
                                  field="position_limits")
            if np.any(lower > upper):
                raise ConfigError(f"lower must be <= upper, got {lower.tolist()} and {upper.tolist()}",
                                  field="position_limits")
            object.__setattr__(self, "position_limits", (lower, upper))
        if self.effort_limit is not None:
            object.__setattr__(self, "effort_limit", _limit_vector(self.effort_limit, "effort_limit", positive=True))
        object.__setattr__(self, "limit_tolerance", nonnegative_number(self.limit_tolerance, "limit_tolerance",
                                                                       unit="rad"))
        if self.effort_trip is not None:
            trip = self.effort_trip
            if not is_number(trip) or not (math.isfinite(trip) and trip >= 1.0):
                raise ConfigError(f"must be a finite number >= 1 [1] or None, got {trip!r}", field="effort_trip")
            object.__setattr__(self, "effort_trip", float(trip))
        if self.force_limit is not None:
            object.__setattr__(self, "force_limit", positive_number(self.force_limit, "force_limit", unit="N"))

    @classmethod
    def for_robot(cls, robot, *, effort_trip: float | None = EFFORT_TRIP, force_limit: float | None = None,
                  limit_tolerance: float = 1e-3, on_fault: str = "hold",
                  divergence: DivergenceRule | None = None) -> Watchdog:
        """The watchdog of ``robot``'s own limits: ``robot.lower``/``upper`` [rad] and ``robot.effort_limit`` [N m].

        A joint whose model gives no effort limit (zero, negative or not finite, as a URDF
        without one gives) is not saturated; a continuous joint has ±inf position limits.

        Args:
            robot: a :class:`~cyclic_arm.robot.Robot` (anything with ``lower``, ``upper`` and
                ``effort_limit``, one entry per joint).
            effort_trip: the factor over the effort limit that trips the watchdog [1] (None: never).
            force_limit: the largest |χ| of a force reading [N] (None: not checked).
            limit_tolerance: how far beyond a position limit counts as outside [rad].
            on_fault: ``"hold"`` or ``"stop"``.
            divergence: the divergence rule (default :class:`~.core.DivergenceRule`).
        """
        try:
            lower, upper, effort = robot.lower, robot.upper, robot.effort_limit
        except AttributeError:
            raise ConfigError(f"must be a Robot (with lower, upper and effort_limit), got {type(robot).__name__}",
                              field="robot") from None
        effort = np.array(effort, dtype=float)
        effort[~(np.isfinite(effort) & (effort > 0))] = np.inf
        return cls(position_limits=(lower, upper), effort_limit=effort, limit_tolerance=limit_tolerance,
                   on_fault=on_fault, divergence=DivergenceRule() if divergence is None else divergence,
                   effort_trip=effort_trip, force_limit=force_limit)


class Servo:
    """The cycle controller and its inner loop, one call per tick of the user's loop.

    Every argument is checked once, where it enters: the constructor's and :meth:`start`'s,
    and each tick's (a wrong type or shape is a :class:`~cyclic_arm.errors.ConfigError` naming
    the argument, and the tick is not served). A reading's value is the watchdog's: a
    non-finite q, q̇ or t, a time that goes backwards, or one more than an interval past the
    current interval's end trips it (:class:`Watchdog`).

    The servo is not thread-safe: one loop calls it, tick after tick; calls from two threads
    at once would interleave the interval bookkeeping and share its buffers (the output of
    :meth:`torque` is one of them, overwritten by the next tick). What it keeps is bounded: the
    log (:class:`ServoLog`, the last ``log_events`` events) and the per-cycle record (the first
    ``record_cycles`` cycles reach :meth:`results`, which says when later ones ran unrecorded).

    Args:
        controller: a :class:`~cyclic_arm.control.CyclicController` whose slow model the
            inner loop realises.
        inner: the inner loop (e.g. :class:`~cyclic_arm.inner.HighGainLoop`); no sampled position loop.
        dt: the nominal tick [s]; it must divide every δ_k.
        watchdog: the limits and the divergence rule, and what a fault does (default :class:`Watchdog`,
            which knows no limits: pass :meth:`Watchdog.for_robot` on a real arm).
        damping_in_plant: the plant applies −D q̇ itself; the servo returns the feed-forward b.
        accel_window: ticks whose velocities give q̈ at an interval end: the slope of their
            least-squares line (2: the difference of the last two, exact on a regular grid; more
            average the noise that jittered ticks put on the difference); at most the ticks of
            the shortest interval.
        guard: called as ``guard(controller, h, k, z_start, w)`` at each interval start; returns the w to send.
        log_events: how many of the last events the log keeps (1 to 1 000 000).
        record_cycles: how many cycles the per-cycle record keeps for :meth:`results` (the first
            ones; None: as many as fit in a quarter of the memory budget,
            :func:`~.core.cycle_record_cap`, about 300 000 cycles of the panda). Later cycles
            run unrecorded, each still checked by the divergence rule.

    Attributes:
        log: the :class:`ServoLog`. cycle, interval: the current ones (0-based).
        fault: why the watchdog acted, or None. done: cycles completed.
    """

    def __init__(self, controller, inner: InnerLoop, *, dt: float, watchdog: Watchdog | None = None,
                 damping_in_plant: bool = False, accel_window: int = 2, guard=None,
                 log_events: int = LOG_EVENTS, record_cycles: int | None = None) -> None:
        if not isinstance(inner, InnerLoop):
            raise ConfigError(f"must be an InnerLoop, got {type(inner).__name__}", field="inner")
        if inner.position_gain is not None:
            raise ConfigError("the servo takes inner loops without a sampled position loop", field="inner")
        _check_controller(controller)
        n = controller.cycle.n
        if getattr(inner, "n", n) != n:
            raise ConfigError(f"is for {inner.n} joints, the controller's cycle for {n}", field="inner")
        self._setup(controller, inner, dt=dt, n=n, points=controller.cycle.points,
                    watchdog=watchdog, damping_in_plant=damping_in_plant, accel_window=accel_window, guard=guard,
                    log_events=log_events, record_cycles=record_cycles)
        self.damping = np.asarray(inner.damping, float)
        # an inner loop that gives its feed-forward's terms is evaluated one tick at a time: the
        # interval's start then costs no interval-sized product (under 1 ms per tick at 1 kHz)
        self._by_tick = hasattr(inner, "feedforward_terms")
        self._b = {} if self._by_tick else {ns: np.zeros((ns + 1, self.n)) for ns in set(self.steps)}
        self._b_rows = {ns: RowViews(b) for ns, b in self._b.items()}  # the grid's row views, made once each
        self._b_start = np.zeros(self.n)
        self._terms: tuple[Any, ...] = ()
        self._rows = tuple(np.zeros((2, self.n)))  # two rows, kept as views: indexing would make new ones
        self._row_tmp = np.zeros(self.n)
        self._i1_rows: dict[int, RowViews] = {}  # the rows of each I₁ the inner loop gives, by its buffer

    def _setup(self, controller, inner, *, dt: float, n: int, points: np.ndarray, watchdog: Watchdog | None,
               damping_in_plant: bool, accel_window: int, guard, log_events: int = LOG_EVENTS,
               record_cycles: int | None = None) -> None:
        """The tick and interval bookkeeping every servo shares: grid, watchdog, log, cycle core, q̈ ring."""
        dog = Watchdog() if watchdog is None else watchdog
        if not isinstance(dog, Watchdog):
            raise ConfigError(f"must be a Watchdog, got {type(dog).__name__}", field="watchdog")
        if not isinstance(damping_in_plant, (bool, np.bool_)):
            raise ConfigError(f"must be True or False, got {damping_in_plant!r}", field="damping_in_plant")
        if guard is not None and not callable(guard):
            raise ConfigError(f"must be callable or None, got {type(guard).__name__}", field="guard")
        self.controller, self.inner = controller, inner
        self.n = n
        self.durations = np.asarray(controller.cycle.durations, float)
        self.dt = positive_number(dt, "dt", unit="s")
        self.steps = interval_steps(self.durations, self.dt)
        self._lengths = [float(d) for d in self.durations]
        self.watchdog = dog
        self.elim = None if dog.effort_limit is None else _per_joint(dog.effort_limit, n, "effort_limit")
        self._neg_elim = None if self.elim is None else -self.elim  # kept: no temporary −E per tick
        self.limits = None if dog.position_limits is None else \
            tuple(_per_joint(x, n, "position_limits") for x in dog.position_limits)
        # the trip bound; None when nothing trips on the torque but a non-finite value
        self._trip_at = None if self.elim is None or dog.effort_trip is None else dog.effort_trip * self.elim
        self.damping_in_plant, self.on_fault = bool(damping_in_plant), dog.on_fault
        self.tol = float(dog.limit_tolerance)
        # the admitted band, tolerance included, computed once rather than at every tick
        self._band = None if self.limits is None else (self.limits[0] - self.tol, self.limits[1] + self.tol)
        self.window = count(accel_window, "accel_window", minimum=2)
        if self.window > min(self.steps):
            # the window is allocated here, and one longer than an interval would mix two intervals' velocities
            raise ConfigError(f"must be at most the {min(self.steps)} ticks of the shortest interval, got "
                              f"{self.window}", field="accel_window")
        self.log = ServoLog(log_events)
        self.fault: str | None = None
        self.cycle = self.interval = 0
        if record_cycles is None:
            record_cycles = cycle_record_cap(len(self.durations), controller.targets.shape[1], n,
                                             controller.basis.size)
        self.core = CycleCore(controller, dog.divergence, n, guard=guard, max_cycles=record_cycles)
        self._grid = {ns: self.dt * np.arange(1, ns + 1) for ns in set(self.steps)}
        self._out, self._tmp, self._hold = np.zeros(n), np.zeros(n), np.zeros(n)
        self._good = np.zeros(n)  # the hold of the last tick the watchdog accepted
        self._motor, self._abs = np.zeros(n), np.zeros(n)
        self._flags = np.zeros(n, dtype=bool)
        self._shape = (n,)
        # every tick's readings [q; q̇] go into one buffer, whose bounds hold all the reading checks:
        # q within the position band (tolerance included) and |q|, |q̇| below ABSURD, NaN never
        self._readings = np.zeros(2 * n)
        self._q_read, self._v_read = self._readings[:n], self._readings[n:]
        lo = np.full(2 * n, -_BELOW_ABSURD)
        hi = -lo
        if self._band is not None:
            np.maximum(lo[:n], self._band[0], out=lo[:n])
            np.minimum(hi[:n], self._band[1], out=hi[:n])
        self._readings_ok = Within(self._readings, lo, hi)
        # the motor torque within ±E (and below ABSURD) is a tick with nothing to trip or saturate;
        # without an effort limit, the output itself below ABSURD
        bound = np.full(n, _BELOW_ABSURD) if self.elim is None else np.minimum(self.elim, _BELOW_ABSURD)
        self._out_ok = Within(self._out, -bound, bound)
        self._motor_ok = Within(self._motor, -bound, bound)
        self._missed_gap = 1.5 * self.dt
        self._vs, self._ts = np.zeros((self.window, n)), np.full(self.window, np.nan)  # ring of the last ticks
        self._v_prev, self._t_prev = np.zeros(n), -np.inf
        self._started = False
        self._t0 = self._end = 0.0
        self._end_at, self._nodes = 0.0, 2  # set by each interval's start
        self._w = np.zeros(controller.basis.size)
        self._points = np.asarray(points, float)

    @property
    def done(self) -> int:
        """Cycles completed."""
        return self.core.done

    # ------------------------------------------------------------------ set-up
    def start(self, q: np.ndarray, qdot: np.ndarray, f_hold: np.ndarray, t: float = 0.0) -> np.ndarray:
        """Begin the cycle at time ``t`` [s] from the arm at (q, q̇), delivering ``f_hold`` [N m].

        ``f_hold`` is the torque that holds the arm where it is (c(q, 0) plus the disturbance at
        rest, from a model or from the drive's current reading). Returns the measured z at t.
        A servo starts once; a new start needs a new servo.
        """
        q, qdot, f_hold, t = self._check_start(q, qdot, f_hold, t)
        self.inner.reset(q, qdot, f_hold)
        z = self.inner.measure(q, qdot, np.zeros(self.n))
        self.core.start(z)
        self._b_start = f_hold + self.damping * qdot  # b(0⁺) = f + D q̇: the holding torque
        self._hold_from(self._b_start, qdot)  # before the first plan moves _b_start to the interval's end
        self._begin(qdot, t, z)
        return z

    def _check_start(self, q, qdot, f_hold, t) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        """The arguments of :meth:`start`, checked: three finite n-vectors and a finite time [s]."""
        if self._started:
            raise SimulationError("the servo has started already: start it once (a new start needs a new servo)",
                                  field="servo")
        if not math.isfinite(_time(t)):
            raise ConfigError(f"must be a finite number [s], got {t!r}", field="t")
        q, qdot, f_hold = (finite_vector(x, self.n, name, unit=unit)
                           for x, name, unit in ((q, "q", "rad"), (qdot, "qdot", "rad/s"), (f_hold, "f_hold", "N m")))
        return q, qdot, f_hold, float(t)

    def _begin(self, qdot: np.ndarray, t: float, z: np.ndarray) -> None:
        """The first interval from time ``t`` [s]."""
        self._v_prev[:], self._t_prev = qdot, t
        self._started = True
        self._begin_interval(0, t, z)

    def _hold_from(self, command: np.ndarray, qdot: np.ndarray) -> None:
        """What a fault before the first accepted tick holds: ``command``, its motor torque saturated to ±E."""
        self._good[:] = command
        if self.elim is not None and self.damping_in_plant:
            motor = command - self.damping * qdot
            self._good[:] = np.clip(motor, -self.elim, self.elim) + self.damping * qdot
        self._hold[:] = self._good

    def _begin_interval(self, k: int, t0: float, z: np.ndarray) -> None:
        w = self.core.plan(self.cycle, k, z)
        self._feedforward(k, w)
        self._w = np.asarray(w, float)
        self.interval, self._t0, self._end = k, t0, t0 + float(self.durations[k])
        self._end_at = self._end - 0.5 * self.dt  # a tick from here on ends the interval
        self._nodes = self.steps[k] + 1  # the grid nodes t_j, j = 0…ns, of this interval
        self.log.add(t0, "plan", f"cycle {self.cycle + 1}, interval {k + 1}")

    def _feedforward(self, k: int, w: np.ndarray) -> None:
        """The feed-forward b of interval k on its grid t_j = j·dt (j = 0…ns), from the plan w."""
        ns = self.steps[k]
        if self._by_tick:
            eta0, eta_dot0, i1 = self.inner.feedforward_terms(self.controller.basis, float(self.durations[k]), w,
                                                              self._grid[ns])
            self._terms = (self._b_start.copy(), eta0, eta_dot0, self._rows_of(i1), np.asarray(w, float),
                           1.0 / self.inner.eps)
            self._b_start = self._row(ns, np.zeros(self.n))
            return
        b = self._b[ns]
        b[0] = self._b_start
        b[1:] = self.inner.feedforward(self.controller.basis, float(self.durations[k]), w, self._grid[ns])
        self._b_start = b[-1].copy()

    def _rows_of(self, i1: np.ndarray) -> RowViews:
        """The row views of I₁, made once per buffer: the inner loop gives the same I₁ for every interval of a length.

        Kept for as many buffers as the cycle has interval lengths (made at the first interval
        of each length, about 0.1 µs a row); an inner loop that gave a new buffer every interval
        would only refill the cache, never grow it.
        """
        owner = i1 if i1.base is None else i1.base
        rows = self._i1_rows.get(id(owner))
        if rows is None or rows.owner is not owner or rows.shape != i1.shape:
            if len(self._i1_rows) >= len(self._grid):
                self._i1_rows.clear()
            rows = self._i1_rows[id(owner)] = RowViews(i1, owner)
        return rows

    def _row(self, j: int, out: np.ndarray) -> np.ndarray:
        """b(t_j) of the current interval into ``out``: b(0) is where the last interval ended."""
        start, eta0, eta_dot0, i1, w, gain = self._terms
        if j == 0:
            out[...] = start
            return out
        np.dot(i1.rows[j - 1], w, out=out)
        out += eta0
        tmp = self._row_tmp
        np.multiply(eta_dot0, j * self.dt, out=tmp)
        out += tmp
        out *= gain
        return out

    def _measure(self, q: np.ndarray, qdot: np.ndarray, qddot: np.ndarray) -> np.ndarray:
        """The slow state z at an interval end, from the tick's measurements."""
        return self.inner.measure(q.copy(), qdot.copy(), qddot)

    def _end_interval(self, t: float, q: np.ndarray, qdot: np.ndarray, qddot: np.ndarray) -> None:
        k, h, core = self.interval, self.cycle, self.core
        z = self._measure(q, qdot, qddot)
        core.record(h, k, z, self._out, self._w, float(np.max(np.abs(q - self._points[k]))))
        if not np.all(np.isfinite(z)):
            self._trip(t, f"non-finite measurement at the end of cycle {h + 1}, interval {k + 1}")
            return
        core.observe(k, z)
        self.log.add(t, "observe", f"cycle {h + 1}, interval {k + 1}")
        if k + 1 == core.r:
            self.cycle = h + 1
            reason = core.end_cycle(h)
            if reason is not None:
                self._trip(t, reason)
                return
        self._begin_interval((k + 1) % core.r, t, z)

    def _trip(self, t: float, reason: str) -> None:
        if self.fault is None:
            self.fault = reason
            self.log.add(t, "fault", reason)

    # ------------------------------------------------------------------ the tick
    def torque(self, t: float, q: np.ndarray, qdot: np.ndarray, *, qddot: np.ndarray | None = None,
               force: np.ndarray | None = None) -> np.ndarray:
        """The torque [N m] to apply from tick time ``t`` [s] until the next tick.

        A tick later than the current interval's end by less than that interval's length ends
        it late (a missed stretch); one later by more, or earlier than the last tick, trips the
        watchdog (a clock that jumps is not the loop's). The same time as the last tick is a
        repeated tick.

        Args:
            t: the tick's time [s] (need not be on the grid).
            q: joint positions [rad], n of them.
            qdot: joint velocities [rad/s], n of them.
            qddot: the caller's acceleration estimate [rad/s²]; default the difference of the
                velocities of the last two ticks (only used at interval ends).
            force: the measured normal force χ [N] of a constrained arm (:class:`HybridServo`).

        Returns:
            A view of the servo's output buffer (copy it to keep it).

        Raises:
            ConfigError: an argument of the wrong type or shape, naming it; the tick is not served.
            SimulationError: before :meth:`start`.
        """
        if not self._started:
            raise SimulationError("call start(q, qdot, f_hold) before the first tick", field="servo")
        if type(t) is not float:
            t = _time(t)
        # the caller's float arrays are taken as they are (no copy); anything else goes through _vector
        # (ndim and len, not shape: reading a shape makes a tuple)
        n = self.n
        if type(q) is not np.ndarray or q.dtype is not _F64 or q.ndim != 1 or len(q) != n:
            q = self._vector(q, "q")
        if type(qdot) is not np.ndarray or qdot.dtype is not _F64 or qdot.ndim != 1 or len(qdot) != n:
            qdot = self._vector(qdot, "qdot")
        if qddot is not None:
            qddot = self._vector(qddot, "qddot")
        self._sense(t, force)
        log = self.log
        log.ticks += 1
        gap = t - self._t_prev
        if gap > log.max_gap and math.isfinite(gap):
            log.max_gap = gap
        if gap > self._missed_gap:
            log.missed_ticks += 1
            log.add(t, "missed tick", f"{gap / self.dt:.2f} dt since the last tick")
        self._q_read[...] = q
        self._v_read[...] = qdot
        # one pass over every reading bound; only a reading it refuses (or a servo after a fault)
        # takes the checks one by one, which name the reason
        if self.fault is None and self._readings_ok() and math.isfinite(t) and t >= self._t_prev \
                and t - self._end <= self._lengths[self.interval]:
            finite = True
        else:
            finite = math.isfinite(t) and _finite(q) and _finite(qdot)
            if self.fault is None:
                self._check_tick(t, q, qdot, finite)
        if self.fault is None and t >= self._end_at:
            tick0 = time.perf_counter()
            acc = qddot if qddot is not None else self._acceleration(t, qdot, gap)
            self._end_interval(t, q, qdot, np.asarray(acc, float))
            log.boundary(time.perf_counter() - tick0)
        out = self._out
        if self.fault is not None and self.on_fault == "stop":
            out.fill(0.0)
        else:
            accepting = self.fault is None
            self._command(t, q, qdot, finite)
            if accepting and self.fault is None:
                self._limit(t, q, qdot, finite)
            else:
                self._limit_held()
        if finite:
            self._v_prev[...] = qdot
            if self.window > 2:  # the ring of the last ticks is read only by a longer window
                slot = log.ticks % self.window
                self._vs[slot], self._ts[slot] = qdot, t
            self._t_prev = t
        return out

    def _vector(self, x: Any, name: str) -> np.ndarray:
        """A tick's reading ``x`` as n floats: the caller's own array when it is one (no copy per tick)."""
        if type(x) is not np.ndarray or x.dtype is not _F64:
            if isinstance(x, (str, bytes)):
                raise ConfigError(f"must be {self.n} numbers, got {type(x).__name__} {x!r}", field=name)
            try:
                x = np.asarray(x, dtype=float)
            except (TypeError, ValueError):
                raise ConfigError(f"must be {self.n} numbers, got {type(x).__name__}", field=name) from None
        if x.shape != self._shape:
            raise ConfigError(f"must be {self.n} numbers, got shape {x.shape}", field=name)
        return x

    def _check_tick(self, t: float, q: np.ndarray, qdot: np.ndarray, finite: bool) -> None:
        """Trip the watchdog on a reading it refuses: non-finite, time out of order, outside the limits."""
        if not finite:
            if math.isfinite(t) and np.all(np.isfinite(q)) and np.all(np.isfinite(qdot)):
                self._trip(t, f"a reading beyond ±{ABSURD:g} at t = {t:.4g} s")
            else:
                self._trip(t, "non-finite state")
        elif t < self._t_prev:
            self._trip(t, f"time went backwards: t = {t:.6g} s after {self._t_prev:.6g} s")
        elif t - self._end > self._lengths[self.interval]:
            self._trip(t, f"time jumped to t = {t:.6g} s, more than one interval past the end of interval "
                          f"{self.interval + 1} at {self._end:.6g} s")
        elif self._band is not None and (_any(np.less(q, self._band[0], out=self._flags))
                                         or _any(np.greater(q, self._band[1], out=self._flags))):
            self._trip(t, f"outside the position limits at t = {t:.4g} s")

    def _motor_torque(self, qdot: np.ndarray) -> np.ndarray:
        """The motor torque of the output: the output itself, or less D q̇ when the plant damps [N m]."""
        if not self.damping_in_plant:
            return self._out
        np.multiply(self.damping, qdot, out=self._motor)
        np.subtract(self._out, self._motor, out=self._motor)
        return self._motor

    def _limit(self, t: float, q: np.ndarray, qdot: np.ndarray, finite: bool) -> None:
        """Trip on a motor torque beyond the trip bound, or else saturate it to ±E; the output then holds it."""
        # the usual tick: the motor torque within ±E (below ABSURD; without E, the output below it),
        # so nothing trips or saturates; one pass decides it
        if self.elim is None:
            if self._out_ok():
                self._good[...] = self._hold
                return
        elif (self._motor_ok() if self._motor_torque(qdot) is self._motor else self._out_ok()):
            self._good[...] = self._hold
            return
        out, flags, mag = self._out, self._flags, self._abs
        if self.elim is None:  # q̇ is finite here, so the motor torque is finite when the output is
            motor, bad = out, not _finite(out)
        else:
            motor = self._motor_torque(qdot)
            np.abs(motor, out=mag)
            bad = self._trip_at is not None and not _all(np.less_equal(mag, self._trip_at, out=flags))
            bad = bad or not _finite(motor)  # NaN compares False above, and with no trip bound it is caught here
        if bad:
            self._trip(t, self._trip_reason(t, motor))
            self._hold[:] = self._good
            if self.on_fault == "stop":
                out.fill(0.0)
                return
            self._command(t, q, qdot, finite)  # the hold, now that a fault is set
            self._limit_held()
            return
        if self.elim is not None and _any(np.greater(mag, self.elim, out=flags)):
            _clip(motor, self._neg_elim, self.elim)
            if self.damping_in_plant:
                np.multiply(self.damping, qdot, out=self._tmp)
                np.add(motor, self._tmp, out=out)
                self._hold[:] = out  # what a later fault holds is what was sent
            self.log.saturated_ticks += 1
        self._good[:] = self._hold

    def _trip_reason(self, t: float, motor: np.ndarray) -> str:
        """Why the motor torque ``motor`` [N m] of the tick at ``t`` [s] tripped the watchdog."""
        if not np.all(np.isfinite(motor)):
            return f"non-finite torque at t = {t:.4g} s"
        if self._trip_at is None or np.all(np.abs(motor) <= self._trip_at):  # finite, but beyond ABSURD
            return f"torque of {float(np.max(np.abs(motor))):.4g} N m at t = {t:.4g} s, beyond ±{ABSURD:g} N m"
        i = int(np.argmax(np.abs(motor) / self._trip_at))
        return (f"commanded torque {motor[i]:.4g} N m on joint {i + 1} at t = {t:.4g} s, beyond "
                f"{self.watchdog.effort_trip:g} × its effort limit {self.elim[i]:.4g} N m")

    def _limit_held(self) -> None:
        """After a fault: a servo that closes −D q̇ itself saturates the held torque to ±E.

        Where the plant damps, the held output is the last accepted one, already within its bound
        at that tick's q̇; it is not re-saturated at a later, possibly false, q̇ reading.
        """
        out = self._out
        if self.elim is not None and not self.damping_in_plant and \
                _any(np.greater(np.abs(out, out=self._abs), self.elim, out=self._flags)):
            _clip(out, self._neg_elim, self.elim)
            self.log.saturated_ticks += 1

    def _sense(self, t: float, force: np.ndarray | None) -> None:
        """Take the tick's force reading at ``t`` [s]; a free arm has none."""
        if force is not None:
            raise ConfigError("a free arm's servo takes no force reading", field="force")

    def _grid_position(self, t: float, rows: int) -> tuple[int, float]:
        """(j, x − j): tick time ``t`` on the interval's grid of ``rows`` nodes t_j = j·dt, at t + dt."""
        # min(max(x, 0), rows − 1) and min(int(x), rows − 2), written as comparisons (the same values)
        x = (t - self._t0) / self.dt + 1.0
        if 0.0 > x:
            x = 0.0
        top = rows - 1.0
        if top < x:
            x = top
        node = round(x)
        if abs(x - node) < 1e-6:  # a tick on the grid takes the grid value itself
            x = float(node)
        j = int(x)
        if rows - 2 < j:
            j = rows - 2
        return j, x - j

    def _command(self, t: float, q: np.ndarray, qdot: np.ndarray, finite: bool) -> None:
        """f = b(t + dt) − D q̇ into the output buffer (b alone when the plant damps); held after a fault."""
        out, tmp = self._out, self._tmp
        if self.fault is None and self._by_tick:
            j, frac = self._grid_position(t, self._nodes)
            if frac:
                lo = self._row(j, self._rows[0])
                np.subtract(self._row(j + 1, self._rows[1]), lo, out=tmp)
                tmp *= frac
                np.add(tmp, lo, out=self._hold)
            else:
                self._row(j, self._hold)
        elif self.fault is None:
            b = self._b_rows[self.steps[self.interval]].rows
            j, frac = self._grid_position(t, self._nodes)
            np.subtract(b[j + 1], b[j], out=tmp)
            tmp *= frac
            np.add(tmp, b[j], out=self._hold)
        out[...] = self._hold
        if not self.damping_in_plant and finite:
            np.multiply(self.damping, qdot, out=tmp)
            out -= tmp

    def _acceleration(self, t: float, qdot: np.ndarray, gap: float) -> np.ndarray:
        """q̈ at tick t from the velocities of the last ``accel_window`` ticks [rad/s²]."""
        if self.window == 2 or np.isnan(self._ts).any():
            return (qdot - self._v_prev) / max(gap, 1e-12)
        ts = np.r_[self._ts, t]
        vs = np.vstack([self._vs, qdot])
        keep = np.argsort(ts)[-self.window:]
        tc = ts[keep] - ts[keep].mean()
        return tc @ (vs[keep] - vs[keep].mean(axis=0)) / (tc @ tc)

    # ------------------------------------------------------------------ results
    def _meta(self) -> dict[str, Any]:
        """The servo's own facts for ``Results.meta``; ``servo_log_incomplete`` when the log's ring dropped events."""
        note = self.log.note()
        return {"servo": self.log.summary(), **({"servo_log_incomplete": note} if note else {})}

    def results(self, *, robot: str, meta: dict[str, Any] | None = None, interrupted: bool = False,
                wall_time_s: float = 0.0, steps: int = 0, limit_violation: dict[str, float] | None = None,
                trajectory: Trajectory | None = None) -> Results:
        """The completed cycles as :class:`~cyclic_arm.results.Results` (the blocks of the controller's layout)."""
        info = run_meta(self.controller, eps=getattr(self.inner, "eps", None), dt=self.dt,
                        inner_loop=type(self.inner).__name__)
        return self.core.results(
            robot=robot, diverged=self.fault is not None and not interrupted, interrupted=interrupted,
            stop_reason="interrupted" if interrupted else self.fault,
            limit_violation=limit_violation or {"position": 0.0, "velocity": 0.0, "effort": 0.0},
            wall_time_s=wall_time_s, steps=steps, meta={**info, **self._meta(), **(meta or {})},
            trajectory=trajectory, joint_points=self._points,
        )
