r"""One checked run: the robot, the controller, the :class:`~.options.RunOptions` and what follows from them.

:func:`prepare_run` makes every check that does not depend on the plant, once, before
anything is allocated: the types, the joints of the cycle against the robot and its limits,
dt against every δ_k, the start, the memory and step budget, and the disturbance's period
(a :class:`~cyclic_arm.disturbance.PeriodicTorque` without one gets the cycle period T). Each
plant then takes the same :class:`Run`.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from ..checks import check_type, finite_vector, is_number
from ..control.cyclic import CyclicController
from ..control.hybrid import HybridCycleController
from ..disturbance import Disturbance, PeriodicTorque
from ..errors import ConfigError, UnitsWarning
from ..inner import InnerLoop
from ..robot import Robot
from .budget import check_run, estimate
from .options import RunOptions

__all__ = ["Run", "degrees_hint", "interval_steps", "prepare_run"]


def interval_steps(durations: np.ndarray, dt: float) -> list[int]:
    """Steps per interval; refuses dt ≤ 0, dt > min δ, or dt not dividing every δ."""
    if not is_number(dt):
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


@dataclass(frozen=True)
class Run:
    """A run every plant can take: checked once by :func:`prepare_run`.

    Attributes:
        robot: the robot of the controller's model (a plant may carry a payload on top of it).
        controller: a :class:`~cyclic_arm.control.CyclicController` or a
            :class:`~cyclic_arm.control.HybridCycleController`.
        options: the run's settings.
        disturbance: d of (1) [N m] with its period filled in, or None.
        inner: the free arm's inner loop, or None (the high-gain loop of ε).
        steps: steps (ticks) per interval.
        q0: the start configuration [rad], before a plant projects it onto its surface.
        initial_force: χ₀ [N] of a constrained arm (default χ_r^d), or None for a free arm.
    """

    robot: Robot
    controller: CyclicController | HybridCycleController
    options: RunOptions
    disturbance: Disturbance | None
    inner: InnerLoop | None
    steps: list[int]
    q0: np.ndarray
    initial_force: np.ndarray | None

    @property
    def constrained(self) -> bool:
        """Whether the arm is on a surface (Section 3)."""
        return isinstance(self.controller, HybridCycleController)

    @property
    def joint_points(self) -> np.ndarray:
        """The cycle's joint points q_k^d (r, n) [rad] (projected on the surface for a constrained arm)."""
        ctrl = self.controller
        return ctrl.joint_points if self.constrained else ctrl.cycle.points

    def rest_disturbance(self, q: np.ndarray) -> np.ndarray:
        """d(0, q, 0) [N m]: the disturbance the holding torque of a start at rest at q [rad] must cancel."""
        n = self.robot.nv
        return self.disturbance.torque(0.0, q, np.zeros(n)) if self.disturbance is not None else np.zeros(n)

    @property
    def limits(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(lower, upper) position [rad], velocity [rad/s] and effort [N m] limits of the robot."""
        robot = self.robot
        return robot.lower, robot.upper, robot.velocity_limit, robot.effort_limit


def degrees_hint(robot: Robot, points: np.ndarray) -> str | None:
    """One line asking whether degrees were meant, when a revolute joint's points span over a turn.

    A cycle whose points on one revolute joint reach beyond ±2π rad, or span more than 2π rad,
    is legal on a continuous joint (or one with wide limits) but is far more often a point
    typed in degrees. The first such joint is named; prismatic joints [m] are never hinted at.
    """
    points = np.asarray(points, float)
    model = robot.model
    for j in range(1, model.njoints):
        if not model.joints[j].shortname().startswith("JointModelR"):  # RX/RY/RZ, unaligned, unbounded
            continue
        column = points[:, model.joints[j].idx_v]
        lo, hi = float(column.min()), float(column.max())
        if max(abs(lo), abs(hi)) > 2 * np.pi or hi - lo > 2 * np.pi:
            return (f"the cycle takes joint {model.names[j]!r} from {lo:g} to {hi:g} rad, more than a turn "
                    "(2π rad): points are in radians; were degrees meant?")
    return None


def _check_time_scales(robot: Robot, points: np.ndarray, durations: np.ndarray, options: RunOptions) -> None:
    """Refuse an ε whose velocity loop is not faster than the shortest interval.

    The slow level of Section 2 holds for ε → 0: the loop f = −(1/ε)(q̇ − η) settles with the
    time constants ε·λ(B(q)) [s]. When the slowest of them, at any point of the cycle, is not
    below the shortest interval δ, the arm cannot follow its plan at all and the run means nothing.
    """
    tau = options.eps * max(float(np.linalg.eigvalsh(robot.mass_matrix(q)).max()) for q in points)
    if not tau < float(durations.min()):
        raise ConfigError(f"{options.eps:g} makes the velocity loop's time constant ε·λ_max(B) = {tau:.3g} s, not "
                          f"below the shortest interval δ = {durations.min():g} s: the slow model needs ε far smaller",
                          field="controller.eps")


def prepare_run(robot: Robot, controller, options: RunOptions | None = None, *,
                disturbance: Disturbance | None = None, inner: InnerLoop | None = None) -> Run:
    """Check a run's arguments for any plant, before anything is allocated.

    Raises:
        ConfigError: a bad argument (named in ``field``), or a run over the budget
            (:mod:`cyclic_arm.sim.budget`).
    """
    check_type(robot, Robot, "robot")
    check_type(controller, (CyclicController, HybridCycleController), "controller")
    options = RunOptions() if options is None else options
    check_type(options, RunOptions, "options")
    check_type(disturbance, Disturbance, "disturbance", optional=True)
    check_type(inner, InnerLoop, "inner", optional=True)
    n = robot.nv
    constrained = isinstance(controller, HybridCycleController)
    if constrained:
        if inner is not None:
            raise ConfigError("a constrained arm's inner loop is law (10), built by the plant", field="inner")
        if controller.n != n:
            raise ConfigError(f"the controller's surface is for {controller.n} joints, robot {robot.name!r} has {n}",
                              field="constraint")
        durations, last, m = controller.durations, controller.joint_points[-1], controller.m
    else:
        cycle = controller.cycle
        if cycle.n != n:
            raise ConfigError(f"each point must have {n} joint values (robot {robot.name!r}), got {cycle.n}",
                              field="cycle.points")
        cycle.check_limits(robot.lower, robot.upper)
        durations, last, m = cycle.durations, cycle.points[-1], 0
    points = controller.joint_points if constrained else cycle.points
    if inner is None:
        _check_time_scales(robot, points, np.asarray(durations, float), options)
    if isinstance(disturbance, PeriodicTorque) and disturbance.period is not None \
            and disturbance.period < 2 * options.dt:
        raise ConfigError(f"{disturbance.period:g} s is below two steps (2 dt = {2 * options.dt:g} s): the run "
                          "cannot resolve such a disturbance", field="disturbance.period")
    hint = degrees_hint(robot, points)
    if hint is not None:
        warnings.warn(hint, UnitsWarning, stacklevel=3)
    steps = interval_steps(np.asarray(durations, float), options.dt)
    # before any buffer exists: the step rows hold q, q̇ (2n), χ (m) and the torque (n) per step
    check_run(estimate(cycles=options.cycles, r=len(durations), state_width=controller.targets.shape[1], n=n,
                       p=controller.basis.size, steps=steps, width=3 * n + m, record=options.record,
                       record_every=options.record_every), max_memory=options.max_memory,
              max_steps=options.max_steps)
    if isinstance(disturbance, PeriodicTorque) and disturbance.period is None:
        disturbance = disturbance.with_period(float(np.sum(durations)))
    if options.q0 is not None:
        q0 = finite_vector(options.q0, n, "simulation.q0", unit="rad")
    else:
        off = np.zeros(n) if options.initial_offset is None else options.initial_offset
        q0 = np.asarray(last, float) + finite_vector(off, n, "simulation.initial_offset", unit="rad")
    chi0 = None
    if constrained:
        chi0 = (controller.forces[-1].copy() if options.initial_force is None
                else finite_vector(options.initial_force, m, "simulation.initial_force", unit="N"))
    elif options.initial_force is not None:
        raise ConfigError("a free arm presses on no surface", field="simulation.initial_force")
    return Run(robot, controller, options, disturbance, inner, steps, q0, chi0)
