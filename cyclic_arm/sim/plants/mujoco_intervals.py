r"""A free arm on MuJoCo, one interval per call of a compiled loop of ``mj_step``.

Within an interval of a free run the servo's command is the feed-forward b(t + dt), a function
of time only (:meth:`~cyclic_arm.inner.HighGainLoop.feedforward_terms`), and MuJoCo's joint
damping closes the velocity loop −D q̇ itself; with a disturbance of time only, the torque of
every tick of the interval is known when it starts. So the interval's commands are computed
at once, on the grid and in the operations of :class:`~cyclic_arm.sim.servo.Servo`, and the
kernel of :mod:`cyclic_arm.native.mujoco_kernel` runs the interval's ticks in C, saturating a
motor torque to its effort limit where the watchdog would. The limit bookkeeping
(:class:`~cyclic_arm.sim.core.Violations`), the recording and the measurement of z at the
interval's end are then taken from the returned states at once, and the interval state machine
is the same :class:`~cyclic_arm.sim.core.CycleCore`. The result equals the Python tick path of
:func:`~.ticked.run_ticks` (tested to 1e-12; on this machine to the last bit), which stays the
reference and the path of hardware.

What the kernel does not do, it reports: a reading beyond ±1e100 or outside the position
limits, a motor torque beyond its trip bound, or a MuJoCo warning (a bad state, which makes
MuJoCo reset its data). Each of them ends the run on the watchdog of the servo, so
:func:`run_intervals` raises :class:`TickPathNeeded` and the plant runs the whole run again on
the tick path, which handles them (a run that ends so costs its compiled part once more, a few
per cent of the tick path). Jittered or missed ticks and a state-dependent disturbance never
take this path (:func:`interval_refusal`).
"""

from __future__ import annotations

import time
from types import ModuleType
from typing import Any, ClassVar

import numpy as np

from ...inner import HighGainLoop
from ...results import Results, Trajectory
from ..core import CycleCore, Recorder, Violations, run_meta
from ..run import Run, interval_steps
from ..servo import Watchdog

__all__ = ["STEP_NAME", "TickPathNeeded", "interval_refusal", "run_intervals"]

#: ``meta["step"]`` of a run on this path (the tick path records ``"servo"``).
STEP_NAME = "native"
#: What the kernel's stop codes mean (0: the interval ran to its end).
_STOPS = {
    1: "a reading beyond ±1e100",
    2: "a position outside the limits",
    3: "a motor torque beyond its trip bound",
    4: "a MuJoCo warning (a bad qpos, qvel or qacc)",
}
#: Samples per part of the recorded trajectory, as the tick loop keeps them.
_PART = 1024


class TickPathNeeded(Exception):
    """The compiled path met what only the tick path's watchdog handles; the message says what."""


def interval_refusal(run: Run, *, jitter: float, missed_every: int) -> str | None:
    """Why a free run cannot take the compiled path (one line), or None when it can.

    Args:
        run: the checked run.
        jitter: the plant's tick jitter [1].
        missed_every: the plant's missed-tick period (0: none).
    """
    if run.constrained:
        return "a constrained arm reads its force every tick"
    if jitter or missed_every:
        return "jittered or missed ticks are the tick loop's"
    disturbance = run.disturbance
    if disturbance is not None and not disturbance.time_only:
        return "a disturbance that depends on the state is evaluated every tick"
    if run.inner is not None:
        return "a given inner loop"
    return None


def _per_joint(x: Any, n: int, fill: float) -> np.ndarray:
    """A watchdog's limit as n floats (one value for all, or one per joint; None is ``fill``)."""
    if x is None:
        return np.full(n, fill)
    return np.array(np.broadcast_to(np.asarray(x, float), (n,)))


class _Interval:
    """The commands of one interval of the servo, and its feed-forward's end b(δ) for the next."""

    def __init__(
        self, inner: HighGainLoop, basis, delta: float, w: np.ndarray, grid: np.ndarray, start: np.ndarray
    ) -> None:
        eta0, eta_dot0, i1 = inner.feedforward_terms(basis, delta, w, grid)
        ns, n = i1.shape[0], i1.shape[1]
        # the rows b(t_j), j = 0…ns, in the order of the servo's _row: (I₁[j] w + η0 + η̇0 (j dt)) / ε
        # (j dt and dt j round alike: the grid's nodes are the servo's j·dt)
        rows = np.empty((ns + 1, n))
        rows[0] = start
        body = rows[1:]
        np.dot(i1.reshape(ns * n, -1), w, out=body.reshape(ns * n))
        body += eta0
        body += eta_dot0 * grid[:, None]
        body *= 1.0 / inner.eps
        self.rows, self.ns, self.w, self.end = rows, ns, w, rows[ns].copy()

    def commands(self, times: np.ndarray, t0: float, dt: float) -> np.ndarray:
        """The servo's command at each tick time ``times`` [s] of the interval started at ``t0`` [s].

        b at t + dt, linearly interpolated between grid nodes (a tick on the grid, to 1e-6 dt,
        takes the node itself), as :meth:`Servo._command` takes it; the last node is reached by
        interpolating from the one before with weight 1, as the servo does. May return a view of
        the rows (the interval's rows are not used after).
        """
        rows, top = self.rows, self.ns
        x = np.minimum(np.maximum((times - t0) / dt + 1.0, 0.0), float(top))
        near = np.rint(x)
        on_grid = np.abs(x - near) < 1e-6
        if times.size == top and on_grid.all() and np.array_equal(near, self._nodes(top)):
            # tick j (0-based) sends node j + 1; the last one as the servo reaches it, from the node
            # before with weight 1: (b_ns − b_ns−1)·1 + b_ns−1, which need not round to b_ns
            out = rows[1:]
            out[-1] -= rows[top - 1]
            out[-1] += rows[top - 1]
            return out
        x = np.where(on_grid, near, x)
        j = np.minimum(x.astype(np.int64), top - 1)
        frac = (x - j)[:, None]
        lo = rows[j]
        out = np.subtract(rows[j + 1], lo)
        out *= frac
        out += lo
        return np.where(frac != 0.0, out, lo)

    _node_cache: ClassVar[dict[int, np.ndarray]] = {}

    @classmethod
    def _nodes(cls, ns: int) -> np.ndarray:
        """1, 2, …, ns as floats: where the ticks of a regular interval sit on its grid."""
        if ns not in cls._node_cache:
            cls._node_cache[ns] = np.arange(1.0, ns + 1.0)
        return cls._node_cache[ns]


class _Recording:
    """The trajectory samples, kept in parts of 1024 as the tick loop keeps them (the cap applies per part)."""

    def __init__(self, recorder: Recorder, every: int) -> None:
        self.recorder, self.every = recorder, every
        self.pending: list[tuple[np.ndarray, ...]] = []
        self.count = 0

    def add(self, first_tick: int, t: np.ndarray, q: np.ndarray, v: np.ndarray, f: np.ndarray) -> None:
        """Keep the samples of the ticks numbered ``first_tick``, … (one per row) whose number divides by every."""
        if not self.recorder.recording:
            return
        ticks = first_tick + np.arange(t.size)
        keep = ticks % self.every == 0
        if not keep.any():
            return
        self.pending.append((t[keep], q[keep], v[keep], f[keep]))
        self.count += int(keep.sum())
        while self.count >= _PART and self.recorder.recording:
            self._flush(_PART)

    def _flush(self, size: int) -> None:
        cols = [np.concatenate([p[i] for p in self.pending]) for i in range(4)]
        part = tuple(c[:size] for c in cols)
        rest = tuple(c[size:] for c in cols)
        self.pending, self.count = ([rest] if rest[0].size else []), rest[0].size
        self.recorder.add(part, float(part[0][-1]))
        if not self.recorder.recording:
            self.pending, self.count = [], 0

    def close(self) -> None:
        """Hand the last samples to the recorder."""
        if self.count and self.recorder.recording:
            self._flush(self.count)


def _trajectory(parts: list[tuple[np.ndarray, ...]]) -> Trajectory:
    """(t, q, q̇, f) of the recorded ticks."""
    return Trajectory(*(np.concatenate([part[i] for part in parts]) for i in range(4)))


def run_intervals(run: Run, engine, inner: HighGainLoop, watchdog: Watchdog, kernel: ModuleType) -> Results:
    """The free cycles of ``run`` on the MuJoCo ``engine``, an interval per kernel call, as :func:`~.ticked.run_ticks`.

    Args:
        run: the checked run (free; :func:`interval_refusal` is None).
        engine: the :class:`~.mujoco.MuJoCoEngine`, its joint damping D the inner loop's.
        inner: the high-gain loop (not started).
        watchdog: the servo's watchdog (its limits, trip bound and divergence rule).
        kernel: the loaded MuJoCo kernel.

    Raises:
        TickPathNeeded: the watchdog would act inside an interval, or MuJoCo warned; nothing of
            the run is kept (the plant runs it again on the tick path).
    """
    ctrl, opts = run.controller, run.options
    n, dt, cycles = engine.n, float(opts.dt), opts.cycles
    durations = np.asarray(ctrl.cycle.durations, float)
    steps = interval_steps(durations, dt)
    grids = {ns: dt * np.arange(1, ns + 1) for ns in set(steps)}
    points = np.asarray(ctrl.cycle.points, float)
    damping = np.asarray(inner.damping, float)
    disturbance = run.disturbance
    r = len(steps)

    tol = float(watchdog.limit_tolerance)
    lower, upper = (None, None) if watchdog.position_limits is None else watchdog.position_limits
    band = (_per_joint(lower, n, -np.inf) - tol, _per_joint(upper, n, np.inf) + tol)
    effort = _per_joint(watchdog.effort_limit, n, np.inf)
    trip = effort * watchdog.effort_trip if watchdog.effort_trip is not None else np.full(n, np.inf)
    unbounded = np.full(n, np.inf)
    qi, vi = (np.ascontiguousarray(a, dtype=np.int32) for a in (engine.qi, engine.vi))
    no_disturbance = np.zeros(0)

    core = CycleCore(ctrl, watchdog.divergence, n, guard=opts.guard)
    viol = Violations(*run.limits)
    recording = _Recording(Recorder(opts.record), opts.record_every)
    model, data = engine.model, engine.data

    # min q, max q, max |q̇|, max |motor torque| over the ticks so far, kept by the kernel
    extremes = np.array([np.full(n, np.inf), np.full(n, -np.inf), np.zeros(n), np.zeros(n)])

    def ticks_of(commands: np.ndarray, times: np.ndarray, first: int, held: bool) -> tuple[np.ndarray, ...]:
        """Run len(commands) ticks from ``times[0]`` [s] (``times`` has one more, the end); states, sent, saturated."""
        m = commands.shape[0]
        dist = no_disturbance if disturbance is None else np.ascontiguousarray(disturbance.sample(times[1:]))
        q, v, sent = np.empty((m + 1, n)), np.empty((m + 1, n)), np.empty((m, n))
        # a held command (after a fault) is neither saturated nor checked by the servo
        lim, bound = (unbounded, unbounded) if held else (effort, trip)
        done, stop, sat = kernel.interval(
            model,
            data,
            qi,
            vi,
            np.ascontiguousarray(commands),
            dist,
            damping,
            lim,
            bound,
            band[0],
            band[1],
            q,
            v,
            sent,
            extremes,
        )
        if stop:
            raise TickPathNeeded(f"{_STOPS[stop]} at t = {times[done]:.6g} s")
        if recording.recorder.recording:
            recording.add(first + 1, times[1:], q[1:], v[1:], sent - damping * v[1:])
        return q, v, sent, sat

    # the servo's start: at rest at q0, holding c(q0, 0) + d(0)
    engine.reset(run.q0, np.zeros(n))
    hold = engine.holding_torque(run.q0) + run.rest_disturbance(run.q0) if opts.start_in_equilibrium else np.zeros(n)
    q_now, v_now = engine.q.copy(), engine.v.copy()
    inner.reset(q_now, v_now, hold)
    z = inner.measure(q_now, v_now, np.zeros(n))
    core.start(z)
    b_start = hold + damping * v_now

    t, ticks, saturated, max_gap, boundary_max = 0.0, 0, 0, 0.0, 0.0
    fault: str | None = None
    interrupted = False
    wall0 = time.perf_counter()
    try:
        h, k = 0, 0
        while True:
            tick0 = time.perf_counter()
            ns = steps[k]
            interval = _Interval(inner, ctrl.basis, float(durations[k]), core.plan(h, k, z), grids[ns], b_start)
            b_start = interval.end
            boundary_max = max(boundary_max, time.perf_counter() - tick0)
            if h == cycles:  # the tick that ended the last cycle sends the next plan's first command
                times = np.array([t, t + dt])
                saturated += ticks_of(interval.commands(times[:1], t, dt), times, ticks, held=False)[3]
                ticks += 1
                break
            # the tick times t_j, accumulated tick by tick as the tick loop's clock is
            times = np.full(ns + 1, dt)
            times[0] = t
            np.add.accumulate(times, out=times)
            q, v, sent, sat = ticks_of(interval.commands(times[:ns], t, dt), times, ticks, held=False)
            ticks += ns
            saturated += sat
            max_gap = max(max_gap, float(np.max(np.diff(times))))
            t = float(times[-1])
            tick0 = time.perf_counter()
            # the tick that ends the interval: z from the velocities of its last two ticks
            acc = (v[ns] - v[ns - 1]) / max(float(times[ns] - times[ns - 1]), 1e-12)
            z = inner.measure(q[ns].copy(), v[ns].copy(), acc)
            core.record(h, k, z, sent[ns - 1], interval.w, float(np.max(np.abs(q[ns] - points[k]))))
            if not np.all(np.isfinite(z)):
                raise TickPathNeeded(f"a non-finite measurement at t = {t:.6g} s")
            core.observe(k, z)
            if k + 1 == r:
                fault = core.end_cycle(h)
                if opts.progress is not None:
                    opts.progress(core.done, cycles)
                boundary_max = max(boundary_max, time.perf_counter() - tick0)
                if fault is not None:  # the servo holds its last command for the tick that tripped
                    times = np.array([t, t + dt])
                    ticks_of(sent[ns - 1 : ns], times, ticks, held=True)
                    ticks += 1
                    break
                h += 1
            k = (k + 1) % r
    except KeyboardInterrupt:
        interrupted = True
    wall = time.perf_counter() - wall0
    viol.update(*extremes)
    recording.close()
    trajectory, cut = recording.recorder.trajectory(_trajectory)
    info: dict[str, Any] = {"plant": engine.name, "step": STEP_NAME}
    if recording.recorder.note is not None:
        info["trajectory_incomplete"] = recording.recorder.note
    servo = {
        "ticks": ticks,
        "saturated_ticks": saturated,
        "missed_ticks": 0,
        "max_tick_gap_s": max_gap,
        "faults": [] if fault is None else [fault],
        "boundary_max_s": boundary_max,
    }
    meta = {**run_meta(ctrl, eps=inner.eps, dt=dt, inner_loop=type(inner).__name__), "servo": servo, **info}
    interrupted = interrupted or cut
    return core.results(
        robot=run.robot.name,
        diverged=fault is not None and not interrupted,
        interrupted=interrupted,
        stop_reason="interrupted" if interrupted else fault,
        limit_violation=viol.worst,
        wall_time_s=wall,
        steps=ticks,
        meta=meta,
        trajectory=trajectory,
        joint_points=points,
    )
