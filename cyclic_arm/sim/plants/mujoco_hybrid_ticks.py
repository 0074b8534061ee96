r"""A constrained arm on MuJoCo's plane contact, the usual ticks of each interval in compiled code.

The tick loop of a constrained run (:func:`~.ticked.run_ticks` with
:class:`~cyclic_arm.sim.servo_hybrid.HybridServo` and the compliant law (10),
:class:`~cyclic_arm.inner.force_laws.CompliantForceLaw`) spends its time in Python: the servo's
checks, the law's B(q), J̃ and S̃ from Pinocchio with two small solves, the force read from
MuJoCo's contact, and the step. Here the kernel of :mod:`cyclic_arm.native.mujoco_kernel`
(``HybridTicks``) runs the usual ticks of an interval in one call: per tick the force reading,
the servo's checks of a usual tick, the law, the watchdog's effort limit (clipping to ±E), the
limit extremes and ``mj_step``, in the operations of the Python path (its two products handed
to BLAS go to numpy's own OpenBLAS), so that a run equals the tick path to the last bit (tested).

Every other tick goes through the servo itself, exactly as :func:`~.ticked.run_ticks` runs it: the
tick that ends an interval (measure, plan, feed-forward), and any tick the kernel does not take
(a force or state reading out of bounds, a time out of order, a torque that trips the watchdog
or is not finite); the kernel leaves such a tick untouched and the loop hands it to the servo,
then goes on in the kernel. So nothing is run twice, and a fault is the servo's own. The servo's
bookkeeping of the ticks the kernel took (tick count, saturated ticks, the longest gap, the last
reading, hold and output) is brought up to date after each call.

What does not take this path (:func:`compiled_refusal`, said in ``meta["tick_path"]``): the
paper's law, a law object built by the caller, a surface model other than a plane on a frame
(m = 1), the tangential feed-forward (it reads the contact's tangential force every tick),
jittered or missed ticks, a disturbance that depends on the state, numpy on a BLAS other than
its wheels' OpenBLAS, and no compiler (or ``$CYCLIC_ARM_NATIVE=0``). A first use builds the
kernel in the background (tens of seconds) and runs on the tick path meanwhile.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np

from ...constraint.base import project
from ...constraint.chart import Chart
from ...constraint.frames import FramePlane
from ...inner.force_laws import CompliantForceLaw
from ...inner.hybrid import HybridHighGainLoop
from ...native.mujoco_kernel import auto_mujoco_hybrid_kernel, numpy_blas
from ...results import Results
from ..core import Recorder, Violations
from ..run import Run
from ..servo import _BELOW_ABSURD, Watchdog
from ..servo_hybrid import HybridServo
from .ticked import _ContactWatch, _part, _trajectory

__all__ = ["STEP_NAME", "compiled_refusal", "run_constrained"]

#: ``meta["step"]`` of a run on this path (the tick path records ``"servo"``).
STEP_NAME = "native"
#: Rows of the recorded trajectory per part, as the tick loop keeps them.
_PART = 1024


def compiled_refusal(plant, run: Run) -> str | None:
    """Why the constrained ``run`` on the MuJoCo ``plant`` cannot take the compiled path (one line), or None."""
    if not plant.compiled:
        return "compiled=False"
    if plant.force_law != "compliant":
        return (
            "only the compliant law (10) is compiled"
            if isinstance(plant.force_law, str)
            else "a tick law built by the caller"
        )
    if plant.jitter or plant.missed_every:
        return "jittered or missed ticks are the tick loop's"
    disturbance = run.disturbance
    if disturbance is not None and not disturbance.time_only:
        return "a disturbance that depends on the state is evaluated every tick"
    ctrl = run.controller
    if getattr(ctrl, "tangential_feedforward", 0.0):
        return "the tangential feed-forward reads the contact's tangential force every tick"
    surface = ctrl.constraint
    if type(surface) is not FramePlane or type(ctrl.chart) is not Chart or ctrl.m != 1:
        return f"the compiled law takes a plane on a frame, not a {type(surface).__name__}"
    if surface.robot.model.nq != surface.robot.model.nv or run.robot.model.nq != run.robot.model.nv:
        return "a model with nq != nv"
    blas = numpy_blas()
    if isinstance(blas, str):
        return blas
    return None


def run_constrained(plant, run: Run, tick_path: Callable[[Run], Results]) -> Results:
    """The constrained ``run`` on ``plant`` (a MuJoCo plant), compiled where it applies, else by ``tick_path``.

    Returns the tick path's Results, with ``meta["tick_path"]`` saying why, when the compiled path
    does not apply (unless ``compiled=False`` asked for it).
    """
    why = compiled_refusal(plant, run)
    kernel = auto_mujoco_hybrid_kernel() if why is None else None
    if why is None and kernel is None:
        why = "no constrained MuJoCo kernel (native kernels disabled, being built, or the build failed)"
    if why is None:
        res = _run(plant, run, kernel)
        if isinstance(res, Results):
            return res
        why = res
    res = tick_path(run)
    if plant.compiled:
        res.meta["tick_path"] = why
    return res


class _Watch(_ContactWatch):
    """The tick loop's count of ticks off the surface, also taking a stretch of ticks at once."""

    def ticks(self, cycle: int, interval: int, count: int, off: int) -> None:
        """Count ``count`` ticks of ``cycle``'s ``interval``, ``off`` of them off the surface."""
        if (cycle, interval) != self.key:
            self.key, self.interval = (cycle, interval), [0, 0]
        for tally in (self.run, self.interval):
            tally[0] += count
            tally[1] += off


def _blas_agrees(ticks, n: int, p: int) -> bool:
    """Whether the kernel's dgesv and dgemv give numpy's bits on a few matrices of the law's sizes."""
    from ...inner.force_laws import _solve

    rng = np.random.default_rng(7)
    for _ in range(3):
        a = rng.standard_normal((n, n)) + n * np.eye(n)
        b, s, x = rng.standard_normal((n, p)), rng.standard_normal((n, p)), rng.standard_normal(p)
        out, sx = np.zeros((n, p)), np.zeros(n)
        ticks.probe(a, b, out, s, x, sx, p)
        ref, ref_sx = np.zeros((n, p)), np.zeros(n)
        _solve(a, b, ref)
        np.matmul(s, x, out=ref_sx)
        if not (np.array_equal(out, ref) and np.array_equal(sx, ref_sx)):
            return False
    return True


def _run(plant, run: Run, kernel) -> Results | str:
    """The run (the set-up of :meth:`~.ticked.TickPlant._constrained`), or why the kernel cannot take it."""
    ctrl, opts, robot = run.controller, run.options, run.robot
    n, dt = robot.nv, opts.dt
    contact = plant.contact_for(run)
    surface = contact.surface(robot)
    inner = HybridHighGainLoop(opts.eps, ctrl.chart.independent, n, ctrl.m)
    dog = Watchdog.for_robot(robot, divergence=opts.divergence)
    servo = HybridServo(
        ctrl,
        inner,
        dt=dt,
        watchdog=dog,
        force_law=plant.force_law,
        force_gain=plant.force_gain,
        inertia=robot.mass_matrix,
        guard=opts.guard,
    )
    law = servo.law
    if (
        type(law) is not CompliantForceLaw
        or servo.window != 2
        or servo.elim is None
        or servo.damping_in_plant
        or getattr(servo, "tangential_gain", 0.0)
    ):
        return "the servo is not the compliant law's usual one"
    engine = plant.engine(robot, damping=np.zeros(n), dt=dt, contact=contact)
    gemv, gesv = numpy_blas()  # type: ignore[misc]
    model = law.surface.robot.model
    ticks = kernel.HybridTicks(
        (model, model.createData(), robot.model, robot.model.createData(), engine.model, engine.data),
        (
            int(law.surface.frame_index),
            np.asarray(law.surface.normal, float),
            np.ascontiguousarray(engine.qi, dtype=np.int32),
            np.ascontiguousarray(engine.vi, dtype=np.int32),
            np.ascontiguousarray(law.chart.independent, dtype=np.int32),
            int(law.chart.dependent[0]),
            int(engine._tip_geom),
            int(engine._plane_geom),
            np.asarray(contact.normal, float),
        ),
        (float(law.gain), float(law.dt * law.gain), float(law.k), int(gemv), int(gesv)),
    )
    if not _blas_agrees(ticks, n, n - 1):
        return "numpy's BLAS gave the kernel other bits than numpy's own calls"
    q0 = project(surface, run.q0, field="simulation.q0")
    chi0 = run.initial_force
    engine.reset(q0, np.zeros(n))
    d0 = run.rest_disturbance(q0)
    hold = engine.holding_torque(q0) + d0 - surface.jacobian(q0).T @ chi0
    # the settling steps of the tick path (each engine.step(hold - d0, dt)), in one call
    ticks.settle(round(plant.settle / dt), hold - d0)
    engine.q[:], engine.v[:] = engine.data.qpos[engine.qi], engine.data.qvel[engine.vi]
    servo.start(engine.q, engine.v, hold, t=0.0, force=engine.force())
    meta = {
        "contact": {
            **contact.settings(engine.name),
            "settle_s": float(plant.settle),
            "plant_damps": servo.damping_in_plant,
        },
        "constraint": surface.name,
    }
    return _loop(servo, engine, run, ticks, meta)


def _loop(servo: HybridServo, engine, run: Run, ticks, meta: dict[str, Any]) -> Results:
    """:func:`~.ticked.run_ticks` on a contact, its usual ticks in the kernel and the others through the servo."""
    opts, disturbance = run.options, run.disturbance
    n, dt, cycles = engine.n, servo.dt, opts.cycles
    viol = Violations(*run.limits)
    recorder = Recorder(opts.record)
    every = opts.record_every
    t, count, done, interrupted = 0.0, 0, 0, False
    watch = _Watch()
    rows: list[tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
    # the kernel's bounds: the servo's own (its readings' band, the force bound, E and the trip bound)
    force_limit = servo.watchdog.force_limit
    chi_bound = _BELOW_ABSURD if force_limit is None else min(force_limit, _BELOW_ABSURD)
    trip = servo._trip_at if servo._trip_at is not None else np.full(n, np.inf)
    limits = (servo.elim, trip, servo._readings_ok.lo, servo._readings_ok.hi)
    extremes = np.array([np.full(n, np.inf), np.full(n, -np.inf), np.zeros(n), np.zeros(n)])
    no_disturbance = np.zeros(0)
    buffers: dict[int, tuple[np.ndarray, ...]] = {}
    hold = np.zeros(n)
    wall0 = time.perf_counter()
    try:
        while servo.done < cycles and servo.fault is None:
            # the usual ticks of the interval under way, up to its end, in the kernel
            k = servo.interval
            ns = servo.steps[k]
            if ns not in buffers:
                buffers[ns] = (np.empty((ns + 2, n)), np.empty((ns + 2, n)), np.empty((ns + 1, n)), np.empty(ns + 2))
            q, v, sent, chi = buffers[ns]
            times = np.full(ns + 2, dt)
            times[0] = t
            np.add.accumulate(times, out=times)  # the loop's clock, t += dt tick by tick
            dist = no_disturbance if disturbance is None else np.ascontiguousarray(disturbance.sample(times[1:]))
            log = servo.log
            grid = (
                servo._t0,
                servo.dt,
                servo._nodes,
                servo._end_at,
                servo._end,
                servo._lengths[k],
                servo._t_prev,
                servo._missed_gap,
            )
            took, stop, saturated, max_gap = ticks.run(
                times,
                servo._uz[ns],
                servo._uc[ns],
                dist,
                grid,
                (chi_bound, log.max_gap),
                limits,
                (q, v, sent, hold, chi, extremes),
            )
            if took:
                log.ticks += took
                log.saturated_ticks += saturated
                log.max_gap = max_gap
                servo._v_prev[...] = v[took - 1]
                servo._t_prev = float(times[took - 1])
                servo._chi[...] = chi[took - 1]
                servo._hold[...] = hold
                servo._good[...] = hold
                servo._out[...] = sent[took - 1]
                engine.q[:], engine.v[:] = q[took], v[took]
                watch.ticks(servo.cycle, k, took, int(np.count_nonzero(chi[:took] <= 0.0)))
                if recorder.recording:
                    first = every - count % every  # the first tick of the stretch the loop records
                    for j in range(first - 1, took, every):
                        rows.append(
                            (
                                float(times[j + 1]),
                                q[j + 1].copy(),
                                v[j + 1].copy(),
                                sent[j].copy(),
                                np.array([chi[j + 1]]),
                            )
                        )
                        if len(rows) >= _PART:
                            recorder.add(_part(rows), float(times[j + 1]))
                t = float(times[took])
                count += took
            if stop == 0:
                continue
            # the tick the kernel left, through the servo, as run_ticks runs it
            reading = engine.force()
            watch.tick(servo.cycle, servo.interval, reading[0] <= 0.0)
            command = servo.torque(t, engine.q, engine.v, force=reading).copy()
            tau = command - disturbance.torque(t + dt, engine.q, engine.v) if disturbance is not None else command
            viol.update(engine.q, engine.q, np.abs(engine.v), np.abs(command))
            engine.step(tau, dt)
            t += dt
            count += 1
            if recorder.recording and count % every == 0:
                rows.append((t, engine.q.copy(), engine.v.copy(), command, engine.force()))
                if len(rows) >= _PART:
                    recorder.add(_part(rows), t)
            if servo.done > done:
                done = servo.done
                if opts.progress is not None:
                    opts.progress(done, cycles)
    except KeyboardInterrupt:
        interrupted = True
    wall = time.perf_counter() - wall0
    viol.update(*extremes)
    if rows:
        recorder.add(_part(rows), t)
    trajectory, cut = recorder.trajectory(_trajectory)
    info = {"plant": engine.name, "step": STEP_NAME, **meta}
    if recorder.note is not None:
        info["trajectory_incomplete"] = recorder.note
    res = servo.results(
        robot=run.robot.name,
        interrupted=interrupted or cut,
        wall_time_s=wall,
        steps=count,
        limit_violation=viol.worst,
        meta=info,
        trajectory=trajectory,
    )
    if servo.fault is not None and not res.interrupted:
        res.stop_reason = watch.reason(servo.fault, engine)
    return res
