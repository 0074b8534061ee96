"""What every engine of a URDF arm shares: the URDF as an engine should load it, and the check at load.

An engine we do not own (MuJoCo, Drake) loads the robot's own URDF, read as Pinocchio read it
(:func:`~cyclic_arm.robot.urdf_xml.read_urdf`): locked joints fixed at their neutral value, no
visual or collision geometry (the arm's own contacts are off, as on our plant), and mimic
joints refused (neither engine's URDF import models them). A locked joint is fixed where the
robot holds it, which is not always its zero: a locked mimic joint sits at its offset
a·q_driver + b, so its value is folded into the fixed joint's origin.

**Inertias an engine refuses.** The principal moments A ≤ B ≤ C of a rigid body satisfy the
triangle inequality A + B ≥ C; URDFs from CAD exports break it (pybullet's xArm6), MuJoCo then
refuses the file and Pinocchio does not care. :func:`engine_urdf` repairs such an inertia
minimally: the principal moments move to the nearest point of the half-space A + B ≥ C
(Euclidean distance, so A and B grow and C shrinks by the same d/3, d = C − A − B, plus a
relative 1e-9 margin for the engine's own eigen-decomposition), the principal axes, the mass
and the centre of mass are kept. One :class:`InertiaRepairWarning` names each link and its
change, and the plants record :func:`inertia_repairs` in ``meta["inertia_repairs"]``. The
controller keeps the URDF's model (robustness to model error is the point of cyclic control);
only the engine's arm is repaired, and :func:`check_dynamics` compares the engine against
Pinocchio's model with the same repair (:func:`reference_model`) and says so.

At load, :func:`check_dynamics` compares the engine's B(q) and g(q) with Pinocchio's at a few
configurations within the limits.
"""

from __future__ import annotations

import warnings
import xml.etree.ElementTree as ET
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from ...errors import ConfigError, RobotModelError
from ...robot import Robot
from ...robot.urdf_xml import read_urdf

__all__ = [
    "MODEL_TOL",
    "InertiaRepair",
    "InertiaRepairWarning",
    "check_dynamics",
    "engine_urdf",
    "inertia_repairs",
    "record_repairs",
    "reference_model",
    "repair_inertias",
]

#: Largest admissible relative mismatch of B(q) and g(q) between an engine and Pinocchio.
MODEL_TOL = 1e-6
#: Relative margin a repaired inertia keeps inside A + B >= C (the engine diagonalises it again).
_MARGIN = 1e-9
#: The inertia attributes of a URDF ``<inertia>``.
_KEYS = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")


class InertiaRepairWarning(UserWarning):
    """An engine's URDF got a link inertia repaired to satisfy the triangle inequality (the controller's did not)."""


@dataclass(frozen=True)
class InertiaRepair:
    """One link's inertia as the URDF gives it and as the engine gets it.

    Attributes:
        link: the URDF link.
        before: its principal moments A ≤ B ≤ C [kg m²], with A + B < C.
        after: the repaired moments [kg m²], A + B ≥ C, same principal axes.
        delta: the change of the inertia matrix about the centre of mass, in the link's
            ``<inertial>`` frame (row-major 3 × 3) [kg m²].
    """

    link: str
    before: tuple[float, float, float]
    after: tuple[float, float, float]
    delta: tuple[float, ...]

    def as_dict(self) -> dict[str, Any]:
        """JSON-able, for ``Results.meta``."""
        return {"link": self.link, "principal_before": list(self.before), "principal_after": list(self.after)}

    def describe(self) -> str:
        """``link 'l': principal moments (A, B, C) -> (A', B', C') kg m^2``."""

        def fmt(v: tuple[float, ...]) -> str:
            return "(" + ", ".join(f"{x:.6g}" for x in v) + ")"

        return f"link {self.link!r}: principal moments {fmt(self.before)} -> {fmt(self.after)} kg m^2"


def _matrix(tag: ET.Element) -> np.ndarray:
    v = {k: float(tag.get(k, "0")) for k in _KEYS}
    return np.array([[v["ixx"], v["ixy"], v["ixz"]], [v["ixy"], v["iyy"], v["iyz"]], [v["ixz"], v["iyz"], v["izz"]]])


def _repair(inertia: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """(moments before, after, repaired matrix) when ``inertia`` breaks A + B >= C, else None.

    An inertia with a negative principal moment is left as it is (no repair of the triangle
    inequality makes it one); the engine refuses it with its own message.

    The nearest point of the half-space A + B − C ≥ 0 to (A, B, C) moves each moment by d/3
    (d = C − A − B) along the half-space's normal (1, 1, −1); the order A ≤ B ≤ C is kept.
    """
    moments, axes = np.linalg.eigh(inertia)  # ascending A <= B <= C, orthonormal axes
    a, b, c = moments
    if a + b >= c or a < 0.0:  # a negative moment is no inertia at all: the engine says so itself
        return None
    shift = (c - a - b) / 3.0 + _MARGIN * c
    after = moments + shift * np.array([1.0, 1.0, -1.0])
    return moments, after, axes @ np.diag(after) @ axes.T


def repair_inertias(root: ET.Element) -> tuple[InertiaRepair, ...]:
    """Repair, in place, every link inertia of the URDF ``root`` that breaks the triangle inequality."""
    out = []
    for link in root.findall("link"):
        tag = link.find("inertial/inertia")
        if tag is None:
            continue
        try:
            inertia = _matrix(tag)
        except ValueError:  # the loader refuses such a file; nothing to repair here
            continue
        fixed = _repair(inertia)
        if fixed is None:
            continue
        before, after, matrix = fixed
        for key, (i, j) in zip(_KEYS, ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)), strict=True):
            tag.set(key, repr(float(matrix[i, j])))
        out.append(
            InertiaRepair(
                link=str(link.get("name")),
                before=tuple(float(x) for x in before),
                after=tuple(float(x) for x in after),
                delta=tuple(float(x) for x in (matrix - inertia).ravel()),
            )
        )
    return tuple(out)


def _read(robot: Robot, engine: str) -> ET.Element:
    if robot.urdf_path is None:
        raise ConfigError(f"robot {robot.name!r} has no URDF for {engine} to load", field="plant.engine")
    try:
        return read_urdf(robot.urdf_path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise ConfigError(f"{engine} cannot read {robot.urdf_path}: {exc}", field="plant.engine") from exc


def inertia_repairs(robot: Robot) -> tuple[InertiaRepair, ...]:
    """The inertia repairs :func:`engine_urdf` makes for ``robot`` (empty without a URDF)."""
    if robot.urdf_path is None:
        return ()
    try:
        root = read_urdf(robot.urdf_path).getroot()
    except (OSError, ET.ParseError):
        return ()
    return repair_inertias(root)


def record_repairs(meta: dict[str, Any], robot: Robot) -> None:
    """Put the inertia repairs of ``robot``'s engine URDF in a run's ``meta`` (``"inertia_repairs"``), if any."""
    repairs = inertia_repairs(robot)
    if repairs:
        meta["inertia_repairs"] = [r.as_dict() for r in repairs]


def reference_model(robot: Robot, repairs: tuple[InertiaRepair, ...]) -> pin.Model:
    """The robot's Pinocchio model with ``repairs`` applied: what an engine loading the repaired URDF simulates.

    Each repair changes a link's rotational inertia about its centre of mass, by ``delta`` in
    its ``<inertial>`` frame: the inertial origin's rotation (read from the URDF) and the link's
    body frame (a link merged by a fixed or locked joint included) turn it into its joint's frame.
    Mass and centre of mass are unchanged, so the change adds to the joint's inertia as it is.
    """
    model = pin.Model(robot.model)
    if not repairs:
        return model
    rpy = {}
    for link in read_urdf(robot.urdf_path).getroot().findall("link"):
        origin = link.find("inertial/origin")
        text = origin.get("rpy", "0 0 0") if origin is not None else "0 0 0"
        rpy[link.get("name")] = [float(x) for x in text.split()]
    for r in repairs:
        if not model.existBodyName(r.link):
            continue  # a link no joint carries (fixed to the world): it moves nothing
        frame = model.frames[model.getBodyId(r.link)]
        rot = np.array(frame.placement.rotation) @ pin.rpy.rpyToMatrix(*rpy.get(r.link, [0.0, 0.0, 0.0]))
        delta = rot @ np.array(r.delta).reshape(3, 3) @ rot.T
        body = model.inertias[frame.parentJoint]
        model.inertias[frame.parentJoint] = pin.Inertia(body.mass, body.lever, body.inertia + delta)
    return model


def _fold_lock(joint: ET.Element, value: float) -> None:
    """Fold the locked ``value`` [rad or m] of a revolute or prismatic ``joint`` into its origin."""
    if value == 0.0 or joint.get("type") not in ("revolute", "continuous", "prismatic"):
        return
    axis_tag = joint.find("axis")
    axis = np.array([float(x) for x in axis_tag.get("xyz", "1 0 0").split()]) if axis_tag is not None else np.eye(3)[0]
    axis = axis / np.linalg.norm(axis)
    origin = joint.find("origin")
    if origin is None:
        origin = ET.SubElement(joint, "origin")
    xyz = np.array([float(x) for x in origin.get("xyz", "0 0 0").split()])
    rot = pin.rpy.rpyToMatrix(*[float(x) for x in origin.get("rpy", "0 0 0").split()])
    if joint.get("type") == "prismatic":
        xyz = xyz + rot @ (value * axis)
    else:
        rot = rot @ pin.AngleAxis(value, axis).toRotationMatrix()
    origin.set("xyz", " ".join(repr(float(x)) for x in xyz))
    origin.set("rpy", " ".join(repr(float(x)) for x in pin.rpy.matrixToRpy(rot)))


def engine_urdf(robot: Robot, engine: str) -> ET.Element:
    """The root of the robot's URDF as ``engine`` should import it (locked joints fixed, no geometry).

    A locked joint is fixed where the robot holds it (a mimic joint at its offset); an inertia
    that breaks the triangle inequality is repaired (:func:`repair_inertias`), with one
    :class:`InertiaRepairWarning` naming each link and its change.

    Raises:
        ConfigError: field ``plant.engine``: no URDF, a URDF that cannot be read, or a mimic joint.
    """
    root = _read(robot, engine)
    for link in root.iter("link"):
        for tag in ("visual", "collision"):
            for el in link.findall(tag):
                link.remove(el)
    locked = set(robot.locked_joints)
    held = robot.locked_values()
    for joint in root.iter("joint"):
        if joint.get("name") in locked:
            _fold_lock(joint, held.get(str(joint.get("name")), 0.0))
            joint.set("type", "fixed")
            for tag in ("limit", "dynamics", "mimic", "axis", "calibration", "safety_controller"):
                for el in joint.findall(tag):
                    joint.remove(el)
        elif joint.find("mimic") is not None:
            raise ConfigError(
                f"joint {joint.get('name')!r} mimics another: the {engine} plant does not model that",
                field="plant.engine",
            )
    repairs = repair_inertias(root)
    if repairs:
        warnings.warn(
            InertiaRepairWarning(
                f"{engine}'s arm {robot.name!r}: inertia repaired to satisfy A + B >= C (the controller keeps the "
                f"URDF's; the load check compares with the repaired model): {'; '.join(r.describe() for r in repairs)}"
            ),
            stacklevel=2,
        )
    return root


def check_dynamics(
    robot: Robot,
    engine: str,
    mass_gravity: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
    *,
    samples: int = 3,
    seed: int = 0,
) -> float:
    """The worst relative mismatch of the engine's B(q) and g(q) against Pinocchio's, at ``samples`` q.

    The reference is the robot's Pinocchio model with the inertia repairs the engine's URDF got
    (:func:`reference_model`; none for most arms), and a mismatch says so.

    Args:
        robot: the arm the engine simulates (its Pinocchio model, repaired as the engine's, is the reference).
        engine: the engine's name, for the message.
        mass_gravity: q [rad] -> (B(q) [kg m²], g(q) [N m]) of the engine, in the robot's joint order.
        samples: configurations compared, uniform within the limits (clipped to ±π).
        seed: seed of their generator.

    Raises:
        RobotModelError: a mismatch above :data:`MODEL_TOL` (relative to the largest entry).
    """
    rng = np.random.default_rng(seed)
    lo, hi = np.maximum(robot.lower, -np.pi), np.minimum(robot.upper, np.pi)
    repairs = inertia_repairs(robot)
    model = reference_model(robot, repairs)
    pdata = model.createData()
    against = "Pinocchio's"
    if repairs:
        against += f" with the repaired inertias of {', '.join(repr(r.link) for r in repairs)}"
    worst = 0.0
    for _ in range(samples):
        q = rng.uniform(lo, hi)
        b_eng, g_eng = mass_gravity(q)
        b_pin = pin.crba(model, pdata, q)
        b_pin = np.triu(b_pin) + np.triu(b_pin, 1).T
        g_pin = np.array(pin.computeGeneralizedGravity(model, pdata, q))
        err_b = float(np.abs(b_eng - b_pin).max() / max(np.abs(b_pin).max(), 1e-12))
        err_g = float(np.abs(g_eng - g_pin).max() / max(np.abs(g_pin).max(), 1.0))
        worst = max(worst, err_b, err_g)
        if err_b > MODEL_TOL or err_g > MODEL_TOL:
            raise RobotModelError(
                f"{engine}'s model of {robot.name!r} differs from {against} at q = "
                f"{np.round(q, 3).tolist()}: relative |ΔB| = {err_b:.3g}, |Δg| = {err_g:.3g} "
                f"(tolerance {MODEL_TOL:g})",
                field="plant.engine",
            )
    return worst
