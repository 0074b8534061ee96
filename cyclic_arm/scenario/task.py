r"""A cycle given in task space: ``[cycle] frame``, ``positions``, ``orientations``, ``seed``.

``positions`` are r points [m] in the base frame. With a ``[constraint]`` they must be on
the surface: 3-D points within 1e-6 m of it or, on a plane, 2-D plane coordinates (u, w) [m]
(:func:`cyclic_arm.ik.plane_point`); the frame defaults to the constraint's. ``orientations``
are r (roll, pitch, yaw) [rad] of the frame (omitted: position only), ``seed`` the joint
values the first point's inverse kinematics starts from [rad]. The joint points are found
when the file is parsed (:func:`cyclic_arm.ik.solve_points`), so that everything downstream
sees an ordinary cycle of joint points.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import ConfigError
from ..ik import Pose, plane_point, rpy_matrix, solve_points
from ..ik.reach import check_reach
from .fields import string, vector
from .spec import ConstraintSpec, RobotSpec, TaskSpaceCycle

__all__ = ["ON_SURFACE_TOL", "TaskRequest", "parse_task", "resolve_task"]

#: Largest distance of a 3-D position from the surface it must lie on [m].
ON_SURFACE_TOL = 1e-6


@dataclass(frozen=True)
class TaskRequest:
    """The validated keys of a task-space ``[cycle]``, before the inverse kinematics."""

    frame: str | None
    positions: tuple[tuple[float, ...], ...]
    orientations: tuple[tuple[float, ...], ...] | None
    seed: tuple[float, ...] | None


def _rows(raw: Any, fld: str, sizes: tuple[int, ...], r: int | None = None) -> tuple[tuple[float, ...], ...]:
    if not isinstance(raw, list) or not raw:
        raise ConfigError("must be a non-empty list of lists of numbers", field=fld)
    rows = tuple(vector(p, f"{fld}[{i}]") for i, p in enumerate(raw))
    for i, row in enumerate(rows):
        if len(row) not in sizes:
            raise ConfigError(f"must have {' or '.join(map(str, sizes))} entries, got {len(row)}", field=f"{fld}[{i}]")
    if len({len(row) for row in rows}) != 1:
        raise ConfigError("all entries must have the same length", field=fld)
    if r is not None and len(rows) != r:
        raise ConfigError(f"must have one entry per position ({r}), got {len(rows)}", field=fld)
    return rows


def parse_task(cyc: dict[str, Any]) -> TaskRequest:
    """Validate the task-space keys of ``[cycle]`` (shapes and types only)."""
    positions = _rows(cyc["positions"], "cycle.positions", (2, 3))
    orientations = None
    if "orientations" in cyc:
        orientations = _rows(cyc["orientations"], "cycle.orientations", (3,), len(positions))
    seed = vector(cyc["seed"], "cycle.seed") if "seed" in cyc else None
    frame = string(cyc["frame"], "cycle.frame") if "frame" in cyc else None
    return TaskRequest(frame, positions, orientations, seed)


def _surface_distance(spec: ConstraintSpec, p: np.ndarray) -> float:
    """Distance of p [m] from the ``[constraint]`` surface [m]."""
    geo = {k: np.asarray(v, float) for k, v in spec.geometry.items()}
    if spec.kind == "plane":
        n = geo["normal"] / np.linalg.norm(geo["normal"])
        return abs(float(n @ p) - float(geo.get("offset", 0.0)))
    if spec.kind == "sphere":
        return abs(float(np.linalg.norm(p - geo["center"])) - float(geo["radius"]))
    d = geo["direction"] / np.linalg.norm(geo["direction"])
    rel = p - geo["center"]
    return float(np.linalg.norm(rel - (rel @ d) * d))


def _targets(request: TaskRequest, constraint: ConstraintSpec | None) -> np.ndarray:
    """The 3-D target points [m]; plane coordinates are mapped, surface distances checked."""
    out = []
    for k, row in enumerate(request.positions):
        fld = f"cycle.positions[{k}]"
        if len(row) == 2:
            if constraint is None or constraint.kind != "plane":
                raise ConfigError("2 coordinates are plane coordinates (u, w) [m]: they need a [constraint] plane; "
                                  "give x, y, z [m]", field=fld)
            geo = constraint.geometry
            out.append(plane_point(geo["normal"], geo.get("offset", 0.0), row))
            continue
        p = np.array(row, float)
        if constraint is not None:
            dist = _surface_distance(constraint, p)
            if dist > ON_SURFACE_TOL:
                raise ConfigError(f"is {dist:.3g} m off the {constraint.kind} (at most {ON_SURFACE_TOL:g} m)",
                                  field=fld)
        out.append(p)
    return np.array(out)


def resolve_task(request: TaskRequest, robot_spec: RobotSpec,
                 constraint: ConstraintSpec | None) -> tuple[np.ndarray, TaskSpaceCycle]:
    """The joint points of a task-space cycle and its record.

    Raises:
        ConfigError: a frame that differs from the constraint's, a position off the surface, a
            seed of the wrong size, or a point unreachable inside the joint limits.
    """
    from ..budgets import check_lifted
    from .build import load_scenario_robot, make_surface

    if constraint is not None and request.frame not in (None, constraint.frame):
        raise ConfigError(f"on a surface the positions are those of the constrained frame {constraint.frame!r}",
                          field="cycle.frame")
    frame = request.frame or (constraint.frame if constraint is not None else None)
    if frame is None:
        raise ConfigError("missing key (the frame the positions are for, e.g. \"tool0\")", field="cycle.frame")
    targets = _targets(request, constraint)
    robot = load_scenario_robot(robot_spec)
    check_reach(robot, frame, targets)  # a point no configuration reaches is refused before any IK iteration
    check_lifted(len(targets), robot.nv, field="cycle.positions")  # before the inverse kinematics of every point
    rotations = [None] * len(targets) if request.orientations is None else [rpy_matrix(o) for o in request.orientations]
    surface = None if constraint is None else make_surface(robot, constraint.kind, frame, constraint.geometry)
    sol = solve_points(robot, frame, [Pose(p, rot) for p, rot in zip(targets, rotations, strict=True)],
                       seed=None if request.seed is None else np.array(request.seed), surface=surface)
    record = TaskSpaceCycle(frame, request.positions, tuple(tuple(map(float, p)) for p in targets),
                            request.orientations, request.seed,
                            tuple(tuple(map(float, q)) for q in sol.joint_points),
                            tuple(map(float, sol.position_residuals)))
    return sol.joint_points, record
