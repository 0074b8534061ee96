r"""The per-tick API: the cycle controller and its inner loop, called by a user's servo loop.

A real arm's loop (ros2_control, libfranka, ur_rtde, a drive's SDK) calls *us* at its rate.
:class:`Servo` keeps the interval bookkeeping of the cycle itself:

* at the tick that starts interval k it plans w (``controller.plan``) from the slow state
  z measured at that tick and computes the interval's feed-forward b(t) on the nominal grid
  t_j = j·dt (``inner.feedforward``);
* at every tick it returns f = b(t + dt) − D q̇ (or b alone when the plant realises the
  velocity loop −D q̇ itself, as MuJoCo's implicit joint damping does), with b linearly
  interpolated for ticks off the grid, saturated to the effort limits;
* at the tick that ends interval k it measures z = [q; q̇; q̈] with q̈ from the velocities of
  the last two ticks (or the caller's estimate) and feeds it back (``controller.observe``).

The feed-forward is taken at the end of the tick period, t + dt, as the simulators take the
time-dependent terms at t_{n+1}; so a plain loop of :meth:`Servo.torque` and semi-implicit
Euler steps reproduces :func:`cyclic_arm.simulate` (tested).

The interval bookkeeping (plan, record, observe, the divergence rule, the Results) is the
:class:`~.core.CycleCore` that our whole-run loop uses too: a user's loop and our simulator
run the same interval state machine.

A :class:`Watchdog` holds (keeps the last feed-forward and the damping, so the arm brakes to
rest at the current point of the plan) or stops (zero torque) when the state is non-finite,
outside the position limits, or the errors grow (the :class:`~.core.DivergenceRule`).
Per-tick work is allocation-free; planning at an interval boundary allocates.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..checks import count
from ..errors import ConfigError, SimulationError
from ..inner import InnerLoop
from ..results import Results, Trajectory
from .core import CycleCore, DivergenceRule, run_meta
from .run import interval_steps

__all__ = ["Servo", "ServoEvent", "ServoLog", "Watchdog"]


@dataclass(frozen=True)
class ServoEvent:
    """Something the servo did or met at time ``t`` [s]: ``kind`` and a ``detail`` line."""

    t: float
    kind: str
    detail: str = ""


@dataclass
class ServoLog:
    """What the servo did, available at any time.

    Attributes:
        events: interval starts and ends, missed ticks, saturations, faults.
        ticks: ticks served.
        saturated_ticks: ticks whose torque was clipped to the effort limits.
        missed_ticks: gaps longer than 1.5 dt between two ticks.
        max_gap: longest gap between two ticks [s].
        boundary_s: wall time of each interval boundary's work (measure, plan, feed-forward) [s].
    """

    events: list[ServoEvent] = field(default_factory=list)
    ticks: int = 0
    saturated_ticks: int = 0
    missed_ticks: int = 0
    max_gap: float = 0.0
    boundary_s: list[float] = field(default_factory=list)

    def summary(self) -> dict[str, Any]:
        """Counts for summary.json (the events themselves are not written)."""
        return {"ticks": self.ticks, "saturated_ticks": self.saturated_ticks, "missed_ticks": self.missed_ticks,
                "max_tick_gap_s": self.max_gap,
                "faults": [e.detail for e in self.events if e.kind == "fault"],
                "boundary_max_s": max(self.boundary_s, default=0.0)}


@dataclass(frozen=True)
class Watchdog:
    """When a servo stops following the plan, and what it does then.

    Attributes:
        position_limits: (lower, upper) [rad]; beyond them the watchdog acts (None: not checked).
        effort_limit: |f| bound per joint [N m]; the torque is saturated to it (None: no saturation).
        limit_tolerance: how far beyond a position limit counts as outside [rad].
        on_fault: ``"hold"`` (last feed-forward and damping) or ``"stop"`` (zero torque).
        divergence: the divergence rule checked after each cycle.
    """

    position_limits: tuple[np.ndarray, np.ndarray] | None = None
    effort_limit: np.ndarray | None = None
    limit_tolerance: float = 1e-3
    on_fault: str = "hold"
    divergence: DivergenceRule = field(default_factory=DivergenceRule)

    def __post_init__(self) -> None:
        if self.on_fault not in ("hold", "stop"):
            raise ConfigError(f"must be 'hold' or 'stop', got {self.on_fault!r}", field="on_fault")
        if not isinstance(self.divergence, DivergenceRule):
            raise ConfigError(f"must be a DivergenceRule, got {type(self.divergence).__name__}", field="divergence")


class Servo:
    """The cycle controller and its inner loop, one call per tick of the user's loop.

    Args:
        controller: a :class:`~cyclic_arm.control.CyclicController` whose slow model the
            inner loop realises.
        inner: the inner loop (e.g. :class:`~cyclic_arm.inner.HighGainLoop`); no sampled position loop.
        dt: the nominal tick [s]; it must divide every δ_k.
        watchdog: the limits and the divergence rule, and what a fault does (default :class:`Watchdog`).
        damping_in_plant: the plant applies −D q̇ itself; the servo returns the feed-forward b.
        accel_window: ticks whose velocities give q̈ at an interval end: the slope of their
            least-squares line (2: the difference of the last two, exact on a regular grid; more
            average the noise that jittered ticks put on the difference).
        guard: called as ``guard(controller, h, k, z_start, w)`` at each interval start; returns the w to send.

    Attributes:
        log: the :class:`ServoLog`. cycle, interval: the current ones (0-based).
        fault: why the watchdog acted, or None. done: cycles completed.
    """

    def __init__(self, controller, inner: InnerLoop, *, dt: float, watchdog: Watchdog | None = None,
                 damping_in_plant: bool = False, accel_window: int = 2, guard=None) -> None:
        if inner.position_gain is not None:
            raise ConfigError("the servo takes inner loops without a sampled position loop", field="inner")
        self._setup(controller, inner, dt=dt, n=controller.cycle.n, points=controller.cycle.points,
                    watchdog=watchdog, damping_in_plant=damping_in_plant, accel_window=accel_window, guard=guard)
        self.damping = np.asarray(inner.damping, float)
        # an inner loop that gives its feed-forward's terms is evaluated one tick at a time: the
        # interval's start then costs no interval-sized product (under 1 ms per tick at 1 kHz)
        self._by_tick = hasattr(inner, "feedforward_terms")
        self._b = {} if self._by_tick else {ns: np.zeros((ns + 1, self.n)) for ns in set(self.steps)}
        self._b_start = np.zeros(self.n)
        self._terms: tuple[np.ndarray, ...] = ()
        self._rows = np.zeros((2, self.n))

    def _setup(self, controller, inner, *, dt: float, n: int, points: np.ndarray, watchdog: Watchdog | None,
               damping_in_plant: bool, accel_window: int, guard) -> None:
        """The tick and interval bookkeeping every servo shares: grid, watchdog, log, cycle core, q̈ ring."""
        dog = Watchdog() if watchdog is None else watchdog
        if not isinstance(dog, Watchdog):
            raise ConfigError(f"must be a Watchdog, got {type(dog).__name__}", field="watchdog")
        self.controller, self.inner = controller, inner
        self.n = n
        self.durations = np.asarray(controller.cycle.durations, float)
        self.steps = interval_steps(self.durations, dt)
        self.dt = float(dt)
        self.watchdog = dog
        self.elim = None if dog.effort_limit is None else np.asarray(dog.effort_limit, float)
        self.limits = None if dog.position_limits is None else tuple(np.asarray(x, float) for x in dog.position_limits)
        self.damping_in_plant, self.on_fault = bool(damping_in_plant), dog.on_fault
        self.tol = float(dog.limit_tolerance)
        self.log = ServoLog()
        self.fault: str | None = None
        self.cycle = self.interval = 0
        self.core = CycleCore(controller, dog.divergence, n, guard=guard)
        self._grid = {ns: self.dt * np.arange(1, ns + 1) for ns in set(self.steps)}
        self._out, self._tmp, self._hold = np.zeros(n), np.zeros(n), np.zeros(n)
        self.window = count(accel_window, "accel_window", minimum=2)
        self._vs, self._ts = np.zeros((self.window, n)), np.full(self.window, np.nan)  # ring of the last ticks
        self._v_prev, self._t_prev = np.zeros(n), -np.inf
        self._started = False
        self._t0 = self._end = 0.0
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
        """
        q, qdot, f_hold = (np.asarray(x, float) for x in (q, qdot, f_hold))
        for name, x in (("q", q), ("qdot", qdot), ("f_hold", f_hold)):
            if x.shape != (self.n,) or not np.all(np.isfinite(x)):
                raise ConfigError(f"must be {self.n} finite values", field=name)
        self.inner.reset(q, qdot, f_hold)
        z = self.inner.measure(q, qdot, np.zeros(self.n))
        self.core.start(z)
        self._b_start = f_hold + self.damping * qdot  # b(0⁺) = f + D q̇: the holding torque
        self._v_prev[:], self._t_prev = qdot, float(t)
        self._started = True
        self._begin_interval(0, float(t), z)
        return z

    def _begin_interval(self, k: int, t0: float, z: np.ndarray) -> None:
        w = self.core.plan(self.cycle, k, z)
        self._feedforward(k, w)
        self._w = np.asarray(w, float)
        self.interval, self._t0, self._end = k, t0, t0 + float(self.durations[k])
        self.log.events.append(ServoEvent(t0, "plan", f"cycle {self.cycle + 1}, interval {k + 1}"))

    def _feedforward(self, k: int, w: np.ndarray) -> None:
        """The feed-forward b of interval k on its grid t_j = j·dt (j = 0…ns), from the plan w."""
        ns = self.steps[k]
        if self._by_tick:
            eta0, eta_dot0, i1 = self.inner.feedforward_terms(self.controller.basis, float(self.durations[k]), w,
                                                              self._grid[ns])
            self._terms = (self._b_start.copy(), eta0, eta_dot0, i1, np.asarray(w, float), 1.0 / self.inner.eps)
            self._b_start = self._row(ns, np.zeros(self.n))
            return
        b = self._b[ns]
        b[0] = self._b_start
        b[1:] = self.inner.feedforward(self.controller.basis, float(self.durations[k]), w, self._grid[ns])
        self._b_start = b[-1].copy()

    def _row(self, j: int, out: np.ndarray) -> np.ndarray:
        """b(t_j) of the current interval into ``out``: b(0) is where the last interval ended."""
        start, eta0, eta_dot0, i1, w, gain = self._terms
        if j == 0:
            out[:] = start
            return out
        np.dot(i1[j - 1], w, out=out)
        out += eta0
        out += eta_dot0 * (j * self.dt)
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
        self.log.events.append(ServoEvent(t, "observe", f"cycle {h + 1}, interval {k + 1}"))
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
            self.log.events.append(ServoEvent(t, "fault", reason))

    # ------------------------------------------------------------------ the tick
    def torque(self, t: float, q: np.ndarray, qdot: np.ndarray, *, qddot: np.ndarray | None = None,
               force: np.ndarray | None = None) -> np.ndarray:
        """The torque [N m] to apply from tick time ``t`` [s] until the next tick.

        Args:
            t: the tick's time [s] (need not be on the grid).
            q: joint positions [rad].
            qdot: joint velocities [rad/s].
            qddot: the caller's acceleration estimate [rad/s²]; default the difference of the
                velocities of the last two ticks (only used at interval ends).
            force: the measured normal force χ [N] of a constrained arm (:class:`HybridServo`).

        Returns:
            A view of the servo's output buffer (copy it to keep it).
        """
        self._sense(force)
        if not self._started:
            raise SimulationError("call start(q, qdot, f_hold) before the first tick", field="servo")
        log = self.log
        log.ticks += 1
        gap = t - self._t_prev
        if gap > log.max_gap and math.isfinite(gap):
            log.max_gap = gap
        if gap > 1.5 * self.dt:
            log.missed_ticks += 1
            log.events.append(ServoEvent(t, "missed tick", f"{gap / self.dt:.2f} dt since the last tick"))
        finite = bool(np.isfinite(q).all() and np.isfinite(qdot).all() and math.isfinite(t))
        if not finite:
            self._trip(t, "non-finite state")
        elif self.limits is not None and (np.any(q < self.limits[0] - self.tol)
                                          or np.any(q > self.limits[1] + self.tol)):
            self._trip(t, f"outside the position limits at t = {t:.4g} s")
        if self.fault is None and t >= self._end - 0.5 * self.dt:
            tick0 = time.perf_counter()
            acc = qddot if qddot is not None else self._acceleration(t, qdot, gap)
            self._end_interval(t, np.asarray(q, float), np.asarray(qdot, float), np.asarray(acc, float))
            log.boundary_s.append(time.perf_counter() - tick0)
        out = self._out
        if self.fault is not None and self.on_fault == "stop":
            out.fill(0.0)
        else:
            self._command(t, q, qdot, finite)
        if self.elim is not None and (np.any(out > self.elim) or np.any(out < -self.elim)):
            np.clip(out, -self.elim, self.elim, out=out)
            log.saturated_ticks += 1
        if finite:
            self._v_prev[:] = qdot
            slot = log.ticks % self.window
            self._vs[slot], self._ts[slot] = qdot, t
        self._t_prev = t
        return out

    def _sense(self, force: np.ndarray | None) -> None:
        """Take the tick's force reading; a free arm has none."""
        if force is not None:
            raise ConfigError("a free arm's servo takes no force reading", field="force")

    def _grid_position(self, t: float, rows: int) -> tuple[int, float]:
        """(j, x − j): tick time ``t`` on the interval's grid of ``rows`` nodes t_j = j·dt, at t + dt."""
        x = min(max((t - self._t0) / self.dt + 1.0, 0.0), rows - 1.0)
        if abs(x - round(x)) < 1e-6:  # a tick on the grid takes the grid value itself
            x = float(round(x))
        j = min(int(x), rows - 2)
        return j, x - j

    def _command(self, t: float, q: np.ndarray, qdot: np.ndarray, finite: bool) -> None:
        """f = b(t + dt) − D q̇ into the output buffer (b alone when the plant damps); held after a fault."""
        out, tmp = self._out, self._tmp
        if self.fault is None and self._by_tick:
            j, frac = self._grid_position(t, self.steps[self.interval] + 1)
            lo = self._row(j, self._rows[0])
            if frac:
                np.subtract(self._row(j + 1, self._rows[1]), lo, out=tmp)
                tmp *= frac
                np.add(tmp, lo, out=self._hold)
            else:
                self._hold[:] = lo
        elif self.fault is None:
            b = self._b[self.steps[self.interval]]
            j, frac = self._grid_position(t, b.shape[0])
            np.subtract(b[j + 1], b[j], out=tmp)
            tmp *= frac
            np.add(tmp, b[j], out=self._hold)
        out[:] = self._hold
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
        """The servo's own facts for ``Results.meta``."""
        return {"servo": self.log.summary()}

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
