r"""Continuous and mimic joints: what Pinocchio makes of them, and what the arm runs on.

**Continuous joints.** Pinocchio parses a URDF ``continuous`` joint as an *unbounded*
revolute joint (``JointModelRUBX/Y/Z``, ``JointModelRevoluteUnboundedUnaligned``): its
configuration is the point (cos θ, sin θ) of the circle, nq = 2 against nv = 1, moved by
``pin.integrate`` and compared by ``pin.difference`` in a chart around a base point. The
slow level of the cycle controller, z = [q; q̇; q̈] with the recursion (4) on it, needs one
global coordinate per joint over a whole cycle: a cycle whose points lie on both sides of
θ = π has no single (cos, sin) chart in which its points, its planned trajectories and its
errors are all continuous, since ``difference`` wraps to (−π, π]. The covering map
θ ∈ ℝ ↦ (cos θ, sin θ) gives that coordinate, and it is exactly a *bounded* revolute joint
of the same axis without position limits.

So :func:`unwrap_continuous` rebuilds a model with each unbounded revolute joint replaced by
the revolute joint of the same axis (``JointModelRX/RY/RZ``, ``JointModelRevoluteUnaligned``)
whose position limits are ±inf: same joint ids and order, placements, inertias, effort and
velocity limits, armature, friction, damping and frames (same parent joints and frames). Its
coordinate is the *unwrapped* angle θ, nq = nv, and every algorithm downstream (ABA, CRBA,
RNEA, frame Jacobians, the compiled steps, the MuJoCo plant, the viewers) sees an ordinary
revolute joint. The kinematics and dynamics at θ equal those of the original model at
q = integrate(neutral, θ) (tested to rounding), and θ = 0 is the original neutral (1, 0).

**Mimic joints.** A URDF ``<mimic joint="d" multiplier="a" offset="b"/>`` on joint m asks
q_m = a q_d + b. Pinocchio 4.1 can model it (``buildModelFromUrdf(..., mimic=True)``: a
``JointModelMimic`` with nv = 0, so the cycle has the driver's coordinates only), and its
CRBA, RNEA and Jacobians honour it, but its ABA does not ("This algorithm does not support
Joint Mimic type"), and ABA is what every simulation step, Python and compiled, integrates
with. Parsed without the flag, the mimic joint becomes an independent joint, which runs to
poses the URDF forbids. :func:`urdf_mimics` reads the tags from the URDF itself so that the
loader can refuse an arm whose mimic joint would move, and lock a mimic joint whose driver
is locked at the value the relation gives.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import RobotModelError
from .urdf_xml import read_urdf

__all__ = [
    "Mimic",
    "joint_coordinates",
    "mimic_group",
    "mimic_joint_names",
    "pinocchio_configuration",
    "unbounded_joints",
    "unwrap_continuous",
    "urdf_mimics",
]

#: unbounded revolute joints about a coordinate axis -> the revolute joint of that axis
_ALIGNED = {"JointModelRUBX": pin.JointModelRX, "JointModelRUBY": pin.JointModelRY, "JointModelRUBZ": pin.JointModelRZ}
_UNALIGNED = "JointModelRevoluteUnboundedUnaligned"

#: per-degree-of-freedom vectors of a pin.Model (length nv), copied whole: the joint order is kept
_TANGENT_VECTORS = (
    "armature",
    "damping",
    "friction",
    "rotorInertia",
    "rotorGearRatio",
    "effortLimit",
    "velocityLimit",
    "lowerEffortLimit",
    "upperEffortLimit",
    "lowerVelocityLimit",
    "upperVelocityLimit",
    "lowerDryFrictionLimit",
    "upperDryFrictionLimit",
)
#: per-configuration vectors (length nq), copied joint by joint
_CONFIG_VECTORS = ("lowerPositionLimit", "upperPositionLimit", "positionLimitMargin")


def unbounded_joints(model: pin.Model) -> tuple[int, ...]:
    """Ids of the unbounded revolute joints of ``model`` (URDF ``continuous``: nq = 2, nv = 1)."""
    return tuple(
        j
        for j in range(1, model.njoints)
        if model.joints[j].shortname() in _ALIGNED or model.joints[j].shortname() == _UNALIGNED
    )


def mimic_joint_names(model: pin.Model) -> tuple[str, ...]:
    """Names of the ``JointModelMimic`` joints of ``model`` (a model built with ``mimic=True``)."""
    return tuple(model.names[j] for j in range(1, model.njoints) if model.joints[j].shortname() == "JointModelMimic")


def _axis(model: pin.Model, j: int) -> np.ndarray:
    """Unit axis of the one-degree-of-freedom revolute joint ``j``, from its motion subspace S = [0; axis]."""
    joint = model.joints[j]
    data = joint.createData()
    joint.calc(data, np.array(pin.neutral(model)))  # the joint reads its own slice of q
    return np.array(data.S, dtype=float).reshape(6)[3:]


def _bounded(model: pin.Model, j: int) -> pin.JointModel:
    """The revolute joint with the axis of the unbounded revolute joint ``j`` of ``model``."""
    kind = model.joints[j].shortname()
    if kind in _ALIGNED:
        return pin.JointModel(_ALIGNED[kind]())
    return pin.JointModel(pin.JointModelRevoluteUnaligned(_axis(model, j)))


def unwrap_continuous(model: pin.Model) -> pin.Model:
    """A copy of ``model`` in which every unbounded revolute joint is a revolute joint without limits.

    Joint ids, order, names, parents and placements, the link inertias, every per-joint vector
    (effort and velocity limits, armature, friction, damping, rotor parameters) and every frame
    (same parent joint and parent frame, same placement, type and inertia) are kept; a rewritten
    joint's position limits are ±inf. Reference configurations are converted to angles
    (:func:`joint_coordinates`). ``model`` itself is not changed, and is returned as a copy when
    it has no unbounded joint.
    """
    ids = set(unbounded_joints(model))
    if not ids:
        return pin.Model(model)
    new = pin.Model()
    new.name = model.name
    new.gravity = pin.Motion(model.gravity)
    for j in range(1, model.njoints):
        joint = model.joints[j]
        jm = _bounded(model, j) if j in ids else pin.JointModel(joint)
        got = new.addJoint(int(model.parents[j]), jm, pin.SE3(model.jointPlacements[j]), model.names[j])
        if got != j:  # addJoint appends: the ids of a tree built in id order are the same
            raise RobotModelError(f"cannot rewrite joint {model.names[j]!r}: it got id {got}, not {j}", field="robot")
        new.inertias[j] = pin.Inertia(model.inertias[j])
    for f in range(1, model.nframes):
        # the inertia of a body frame is already part of model.inertias: do not add it twice
        new.addFrame(pin.Frame(model.frames[f]), False)
    if new.nframes != model.nframes or new.nv != model.nv:
        raise RobotModelError(
            f"rewriting the continuous joints of {model.name!r} changed its frames or joints", field="robot"
        )
    for name in _TANGENT_VECTORS:
        if hasattr(model, name):
            setattr(new, name, np.array(getattr(model, name), dtype=float))
    for name in _CONFIG_VECTORS:
        if not hasattr(model, name):
            continue
        old, out = np.array(getattr(model, name), dtype=float), np.zeros(new.nq)
        for j in range(1, model.njoints):
            a, b = model.joints[j], new.joints[j]
            if j in ids:
                # a continuous joint has no position limit, and no margin to keep from one
                out[b.idx_q] = {"lowerPositionLimit": -np.inf, "upperPositionLimit": np.inf}.get(name, 0.0)
            else:
                out[b.idx_q : b.idx_q + b.nq] = old[a.idx_q : a.idx_q + a.nq]
        setattr(new, name, out)
    for entry in model.referenceConfigurations:  # a std::map binding: entries with key() and data()
        new.referenceConfigurations[entry.key()] = joint_coordinates(model, np.asarray(entry.data(), dtype=float))
    return new


def pinocchio_configuration(model: pin.Model, theta: np.ndarray) -> np.ndarray:
    """Configuration of ``model`` (continuous joints as (cos θ, sin θ)) at joint coordinates ``theta``.

    q = integrate(neutral, θ): on a revolute or prismatic joint q = θ [rad or m] (their
    neutral is 0), on a continuous joint (cos θ, sin θ) for any real θ [rad].
    """
    theta = np.asarray(theta, dtype=float)
    return np.array(pin.integrate(model, pin.neutral(model), theta))


def joint_coordinates(model: pin.Model, q: np.ndarray) -> np.ndarray:
    """Joint coordinates θ of a configuration ``q`` of ``model``: the inverse of :func:`pinocchio_configuration`.

    θ = difference(neutral, q): a continuous joint's angle comes back wrapped to (−π, π] [rad]
    (the circle does not remember turns); the other joints' values are returned as they are.
    """
    q = np.asarray(q, dtype=float)
    return np.array(pin.difference(model, pin.neutral(model), q))


@dataclass(frozen=True)
class Mimic:
    """One URDF ``<mimic>`` tag: joint ``joint`` follows q = ``multiplier`` · q_``driver`` + ``offset``."""

    joint: str
    driver: str
    multiplier: float = 1.0
    offset: float = 0.0


#: URDF joint types with one degree of freedom: the ones a <mimic> tag can bind
_MOVABLE = frozenset({"revolute", "continuous", "prismatic"})


def urdf_mimics(urdf: Path) -> tuple[Mimic, ...]:
    """The ``<mimic>`` tags of the movable joints of ``urdf``, in file order (empty when it cannot be read).

    The URDF is read as XML: Pinocchio's parser, without its ``mimic`` flag, drops the tags.
    A tag on a ``fixed`` joint binds nothing (the joint does not move) and is left out.
    Defaults are the URDF's (multiplier 1, offset 0); a value that is not a number is NaN.
    """
    try:
        root = read_urdf(urdf).getroot()
    except (ET.ParseError, OSError):  # the parser proper reports a file it cannot read
        return ()
    out = []
    for joint in root.findall("joint"):  # top-level joints: <transmission> has <joint> children too
        tag = joint.find("mimic")
        if tag is None or joint.get("type") not in _MOVABLE:
            continue
        try:
            multiplier, offset = float(tag.get("multiplier", 1.0)), float(tag.get("offset", 0.0))
        except ValueError:
            multiplier, offset = float("nan"), float("nan")
        out.append(Mimic(str(joint.get("name")), str(tag.get("joint", "")), multiplier, offset))
    return tuple(out)


def mimic_group(mimics: tuple[Mimic, ...], joints: set[str] | frozenset[str]) -> tuple[str, ...]:
    """The joints to lock so that ``mimics`` hold: each mimic joint and its driver when the driver is in ``joints``.

    In tag order, driver first, each name once.
    """
    out: list[str] = []
    for m in mimics:
        for name in (m.driver, m.joint):
            if name in joints and name not in out:
                out.append(name)
    return tuple(out)
