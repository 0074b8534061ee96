r"""The whole-run loop of a plant we own: a :class:`ClosedLoop` advanced interval by interval.

At the start of interval k of cycle h the loop asks the :class:`~.core.CycleCore` for w (the
controller's plan, changed by an optional guard); the closed loop (the inner loop closed
around our plant) runs the interval and reports the measured slow state z at its end; the
core records it, feeds it back and applies the divergence rule after each cycle, and
assembles the :class:`~cyclic_arm.results.Results`. The loop decides nothing about the law,
and a closed loop never knows which law drives it. A plant advanced tick by tick (an engine,
a user's hardware) goes through the same core from a servo (:mod:`.servo`).

Interrupts: Ctrl-C (or SIGTERM, which the CLI turns into the same exception) inside the
cycles stops the run and keeps the completed cycles. One during the assembly of the recorded
trajectory drops the trajectory, not the cycles; so does running out of memory there. The
recording itself is capped (:class:`~.core.Recorder`).
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import SimulationError
from ..results import Results, Trajectory
from .core import CycleCore, Recorder, Violations
from .run import Run

__all__ = ["ClosedLoop", "IntervalReport", "RunStopped", "run_cycles"]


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
    """An inner loop closed around our plant, advanced one interval at a time by :func:`run_cycles`.

    Attributes:
        n: joints.
        step_name: the step loop that integrates the plant (``meta["step"]``).
    """

    n: int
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



def run_cycles(arm: ClosedLoop, run: Run, *, meta: dict[str, Any]) -> Results:
    """Run the cycles of ``run`` on the closed loop ``arm`` and return the Results.

    Args:
        arm: the inner loop closed around the plant.
        run: the checked run (its controller, options, steps and limits).
        meta: controller and integration facts for ``Results.meta``.

    Returns:
        Results for the completed cycles (a diverged or interrupted run keeps what it completed).
    """
    controller, opts = run.controller, run.options
    cycles, steps, progress = opts.cycles, run.steps, opts.progress
    r, durations = len(steps), np.asarray(controller.cycle.durations, float)
    core = CycleCore(controller, opts.divergence, arm.n, guard=opts.guard)
    viol = Violations(*run.limits)
    recorder = Recorder(opts.record)
    diverged, interrupted, reason = False, False, None
    t_now, step_count = 0.0, 0
    z = arm.start()
    core.start(z)
    wall0 = time.perf_counter()
    try:
        with np.errstate(all="ignore"):
            for h in range(cycles):
                for k in range(r):
                    w = core.plan(h, k, z)
                    rep = arm.interval(h, k, w, t_now, step_count, recorder.recording)
                    recorder.add(rep.samples, t_now)
                    t_now += float(durations[k])
                    step_count += steps[k]
                    z = rep.z
                    core.record(h, k, z, rep.torque, w, rep.true_error)
                    viol.update(rep.q_lo, rep.q_hi, rep.v_abs, rep.f_abs)
                    if rep.stop is not None:
                        diverged, reason = True, rep.stop
                        break
                    core.observe(k, z)
                if diverged:
                    break
                reason = core.end_cycle(h)
                diverged = reason is not None
                if progress is not None:
                    progress(core.done, cycles)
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
    trajectory, cut = recorder.trajectory(arm.trajectory)
    if cut:
        interrupted, reason = True, reason if interrupted else "interrupted while the trajectory was assembled"
    info = {**meta, **arm.meta(), "step": arm.step_name}
    if recorder.note is not None:
        info["trajectory_incomplete"] = recorder.note
    fields: dict[str, Any] = {"robot": run.robot.name, "diverged": diverged, "limit_violation": viol.worst,
                              "wall_time_s": wall, "steps": step_count, "meta": info, "trajectory": trajectory,
                              "joint_points": run.joint_points}
    try:
        return core.results(interrupted=interrupted, stop_reason=reason, **fields)
    except KeyboardInterrupt:  # stacking takes milliseconds: this is the run's interrupt, and it is done again
        return core.results(interrupted=True, stop_reason=reason if interrupted else "interrupted", **fields)
