r"""The joint points of a task-space cycle, by differential IK with pink on Pinocchio.

For each point the configuration is driven onto the target pose by repeated QP steps of
pink (``solve_ik``): the frame task's error e(q) (position [m], and orientation [rad] when
one is given) is reduced by Δq with J Δq = −e in the least-squares sense, subject to the
joint limits shrunk by ``margin`` (pink's ``ConfigurationLimit``) and, on a surface, to the
surface v(q) = 0 as an equality (J_v Δq = −v). The steps stop when the residual is below
``tol`` or stalls. Each point starts from the previous point's solution (the first from
``seed``), so that the arm stays on one branch of its inverse kinematics.

A point whose residual stays above ``accept`` [m] is refused: unreachable, or reachable
only outside the (shrunk) limits, which a second solve without limits tells apart.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..checks import finite_vector
from ..constraint.base import Constraint
from ..errors import ConfigError, RobotNotFound
from ..robot import Robot
from .targets import Pose

__all__ = ["IKSolution", "solve_points"]


@dataclass(frozen=True)
class IKSolution:
    """Joint points found for a task-space cycle.

    Attributes:
        joint_points: (r, nv) configurations [rad].
        position_residuals: (r,) |p(q_k) − p_k| [m].
        orientation_residuals: (r,) |log(R(q_k)ᵀ R_k)| [rad] (0 where no orientation was asked).
        steps: (r,) QP steps taken per point.
    """

    joint_points: np.ndarray
    position_residuals: np.ndarray
    orientation_residuals: np.ndarray
    steps: np.ndarray


def _pink():
    try:
        import pink
        import qpsolvers
        from pink.limits import ConfigurationLimit
        from pink.tasks import FrameTask, Task
    except ImportError as exc:
        raise ConfigError(
            "task-space points need pink (inverse kinematics on Pinocchio): pip install 'cyclic_arm[ik]'",
            field="cycle.positions",
        ) from exc
    solvers = [s for s in ("daqp", "proxqp", "quadprog") if s in qpsolvers.available_solvers]
    if not solvers:
        raise ConfigError("pink needs a QP solver: pip install daqp", field="cycle.positions")
    return pink, ConfigurationLimit, FrameTask, Task, solvers[0]


def _surface_task(task_base, surface: Constraint):
    """A pink task whose error is v(q) and Jacobian ∂v/∂q: the surface as an IK equality."""

    class SurfaceTask(task_base):
        def __init__(self) -> None:
            super().__init__(cost=1.0)

        def compute_error(self, configuration) -> np.ndarray:
            return np.asarray(surface.value(configuration.q), float)

        def compute_jacobian(self, configuration) -> np.ndarray:
            return np.asarray(surface.jacobian(configuration.q), float)

        def __repr__(self) -> str:
            return f"SurfaceTask({surface.name})"

    return SurfaceTask()


def _limited_model(robot: Robot, margin: float) -> pin.Model:
    """A model copy whose finite position limits are moved inwards by ``margin`` [rad or m]."""
    model = pin.Model(robot.model)
    lo, hi = np.array(model.lowerPositionLimit), np.array(model.upperPositionLimit)
    finite = np.isfinite(lo) & np.isfinite(hi) & (hi - lo > 2 * margin)
    lo[finite] += margin
    hi[finite] -= margin
    model.lowerPositionLimit, model.upperPositionLimit = lo, hi
    return model


def _unlimited_model(robot: Robot) -> pin.Model:
    """A model copy without position limits (to tell "outside the limits" from "unreachable")."""
    model = pin.Model(robot.model)
    model.lowerPositionLimit = np.full(model.nq, -np.inf)
    model.upperPositionLimit = np.full(model.nq, np.inf)
    return model


def _residuals(robot: Robot, q: np.ndarray, fid: int, pose: Pose) -> tuple[float, float]:
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    placement = data.oMf[fid]
    pos = float(np.linalg.norm(placement.translation - pose.position))
    rot = 0.0 if pose.rotation is None else float(np.linalg.norm(pin.log3(placement.rotation.T @ pose.rotation)))
    return pos, rot


def _solve_one(
    robot: Robot,
    model: pin.Model,
    frame: str,
    pose: Pose,
    q0: np.ndarray,
    *,
    limits: bool,
    surface: Constraint | None,
    tol: float,
    max_steps: int,
) -> tuple[np.ndarray, int]:
    pink, configuration_limit, frame_task, task_base, solver = _pink()
    configuration = pink.Configuration(model, model.createData(), q0.copy())
    task = frame_task(frame, position_cost=1.0, orientation_cost=0.0 if pose.rotation is None else 1.0)
    rotation = np.eye(3) if pose.rotation is None else pose.rotation
    task.set_target(pin.SE3(rotation, np.asarray(pose.position, float)))
    constraints = [] if surface is None else [_surface_task(task_base, surface)]
    bounds = [configuration_limit(model, config_limit_gain=0.9)] if limits else []
    fid = robot.frame_id(frame)
    steps = 0
    while steps < max_steps:
        pos, rot = _residuals(robot, configuration.q, fid, pose)
        if pos < tol and rot < tol:
            break
        steps += 1
        try:
            v = pink.solve_ik(
                configuration,
                [task],
                1.0,
                solver=solver,
                damping=1e-12,
                limits=bounds,
                constraints=constraints,
                safety_break=False,
            )
        except pink.exceptions.NoSolutionFound:
            break
        if not np.all(np.isfinite(v)) or np.linalg.norm(v) < 1e-15:
            break
        configuration.integrate_inplace(v, 1.0)
    return np.array(configuration.q), steps


#: Configurations drawn within the limits, and the best of them the search restarts from, when a point fails.
CLOSEST_SAMPLES, CLOSEST_SEEDS = 2000, 4


def _closest(robot: Robot, model: pin.Model, frame: str, pose: Pose, tried: np.ndarray, *,
             surface: Constraint | None, tol: float, max_steps: int) -> tuple[float, float]:
    """The closest (position [m], orientation [rad]) residual found for an unreachable pose.

    One IK solve can stall far from the target (at a singular or limit-bound configuration), so
    the distance a refusal reports is the best of: the solve from ``tried``, the ``CLOSEST_SAMPLES``
    configurations drawn uniformly within the (shrunk) limits (a fixed seed keeps the message
    reproducible), and a bounded least-squares descent of |p(q) − p*|² (with the orientation error
    when a rotation is asked) from the ``CLOSEST_SEEDS`` best of them. The descent never ends above
    its start, so the reported distance is never beyond a random sample's closest. On a surface
    the samples are off it: they only seed IK solves with the surface as an equality.
    """
    from scipy.optimize import least_squares

    fid = robot.frame_id(frame)
    lo, hi = np.array(model.lowerPositionLimit), np.array(model.upperPositionLimit)
    lo, hi = np.where(np.isfinite(lo), lo, -np.pi), np.where(np.isfinite(hi), hi, np.pi)
    samples = np.random.default_rng(0).uniform(lo, hi, (CLOSEST_SAMPLES, robot.nv))
    candidates = [_residuals(robot, tried, fid, pose)]
    scores = [sum(_residuals(robot, q, fid, pose)) for q in samples]
    best = [samples[i] for i in np.argsort(scores)[:CLOSEST_SEEDS]]
    if surface is not None:
        for q0 in best:
            q, _ = _solve_one(robot, model, frame, pose, q0, limits=True, surface=surface, tol=tol,
                              max_steps=max_steps)
            candidates.append(_residuals(robot, q, fid, pose))
        return min(candidates, key=sum)
    data = robot.model.createData()

    def error(q: np.ndarray) -> np.ndarray:
        pin.framesForwardKinematics(robot.model, data, q)
        m = data.oMf[fid]
        e = m.translation - pose.position
        return e if pose.rotation is None else np.concatenate([e, pin.log3(m.rotation.T @ pose.rotation)])

    def jacobian(q: np.ndarray) -> np.ndarray:
        return pin.computeFrameJacobian(robot.model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)[:3]

    # the orientation error's Jacobian is not the frame's angular one: differences there
    jac = jacobian if pose.rotation is None else "2-point"
    for q0 in best:
        candidates.append(_residuals(robot, q0, fid, pose))
        fit = least_squares(error, q0, jac=jac, bounds=(lo, hi), max_nfev=max_steps)
        candidates.append(_residuals(robot, fit.x, fid, pose))
    return min(candidates, key=sum)


def solve_points(
    robot: Robot,
    frame: str,
    poses: Sequence[Pose],
    *,
    seed: np.ndarray | None = None,
    margin: float = 0.05,
    surface: Constraint | None = None,
    tol: float = 1e-10,
    accept: float = 1e-6,
    max_steps: int = 200,
    field: str = "cycle.positions",
) -> IKSolution:
    """Joint points that put ``frame`` at each pose, inside the limits shrunk by ``margin``.

    Args:
        robot: the arm (fixed base, nq = nv; a continuous joint's coordinate is its unwrapped angle,
            without limits).
        frame: the frame placed at the poses.
        poses: the targets, in the base frame.
        seed: configuration the first point starts from [rad]; default the neutral one,
            moved inside the limits.
        margin: distance kept from each finite joint limit [rad or m].
        surface: a constraint the points must satisfy exactly (the surface of a hybrid cycle).
        tol: residual at which the steps stop [m, rad].
        accept: largest residual accepted [m, rad]; above it the point is refused.
        max_steps: QP steps per point.
        field: the scenario field named in errors.

    Raises:
        ConfigError: an unknown frame, a seed of the wrong size, or a point unreachable within
            the limits (the message names the point and its residual in metres).
    """
    if robot.model.nq != robot.nv:
        # a Robot's continuous joints are unwrapped to revolute ones (nq = nv); this guards a model built otherwise
        raise ConfigError("task-space points need nq == nv (no spherical, planar or free-flyer joints)", field=field)
    try:
        robot.frame_id(frame)
    except RobotNotFound as err:
        raise RobotNotFound(err.message, field="cycle.frame") from None
    model = _limited_model(robot, margin)
    lo, hi = np.array(model.lowerPositionLimit), np.array(model.upperPositionLimit)
    if seed is None:
        q = np.clip(pin.neutral(robot.model), lo, hi)
    else:
        q = np.clip(finite_vector(seed, robot.nv, "cycle.seed", unit="rad", items="joint values"), lo, hi)
    fid = robot.frame_id(frame)
    points, pres, ores, steps = [], [], [], []
    for k, pose in enumerate(poses):
        q, n = _solve_one(robot, model, frame, pose, q, limits=True, surface=surface, tol=tol, max_steps=max_steps)
        pos, rot = _residuals(robot, q, fid, pose)
        if not (pos <= accept and rot <= accept):
            free, _ = _solve_one(
                robot,
                _unlimited_model(robot),
                frame,
                pose,
                q,
                limits=False,
                surface=surface,
                tol=tol,
                max_steps=max_steps,
            )
            fpos, frot = _residuals(robot, free, fid, pose)
            where = (
                f"reachable only outside the joint limits (less a margin of {margin:g})"
                if fpos <= accept and frot <= accept
                else "unreachable"
            )
            pos, rot = _closest(robot, model, frame, pose, q, surface=surface, tol=tol, max_steps=max_steps)
            raise ConfigError(
                f"point {k + 1} at {np.round(pose.position, 6).tolist()} m is {where}: the "
                f"closest {frame!r} gets is {pos:.3g} m away"
                + (f" and {rot:.3g} rad turned" if pose.rotation is not None else ""),
                field=f"{field}[{k}]",
            )
        points.append(q.copy())
        pres.append(pos)
        ores.append(rot)
        steps.append(n)
    return IKSolution(np.array(points), np.array(pres), np.array(ores), np.array(steps))
