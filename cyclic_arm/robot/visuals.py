"""What the viewers draw of a robot: its visual meshes, or a stand-in when they are missing.

A URDF often travels without its meshes. Rather than refusing to draw it, the viewers use,
in this order: the URDF's visual geometry when every visual mesh is found and it loads; its
collision geometry when every collision mesh is found and it loads; else simple shapes built
from the kinematic model alone (:func:`kinematic_shapes`). The stand-in comes with a
:class:`MeshFallbackWarning` saying which. Missing meshes are never handed to Pinocchio,
which would search the ROS package paths for them (see :mod:`~cyclic_arm.robot.meshes`), and
the files loaded are the private copies :func:`~cyclic_arm.robot.meshes.copy_meshes` made from
the descriptors it checked, never the checked paths again.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .capture import native_output
from .meshes import MeshCopies

__all__ = ["DRAWN", "MeshFallbackWarning", "kinematic_shapes", "visual_geometry"]

#: What a stand-in is made of -> how the warning says it.
DRAWN = {
    "collision": "its collision geometry",
    "shapes": "capsules and spheres from its kinematic model",
}

#: RGBA colours [1] of the stand-ins: links (and collision geometry), joints.
LINK_COLOR = np.array([0.55, 0.6, 0.7, 1.0])
JOINT_COLOR = np.array([0.95, 0.5, 0.1, 1.0])

#: Below this a length counts as zero [m]: coincident joints get no capsule between them.
_TINY = 1e-9

#: Reach [m] assumed for sizing the shapes of a model with no lengths at all.
_DEFAULT_REACH = 0.1


class MeshFallbackWarning(UserWarning):
    """A robot's visual meshes are missing, so the viewers draw a stand-in.

    Attributes:
        robot: the robot's name.
        missing: the first missing visual mesh URI, or None when there is no URDF.
        drawn: ``"collision"`` or ``"shapes"`` (see :data:`DRAWN`).
    """

    def __init__(self, message: str, *, robot: str, missing: str | None, drawn: str) -> None:
        super().__init__(message)
        self.robot = robot
        self.missing = missing
        self.drawn = drawn


def _joint_frame(model: pin.Model, joint: int) -> int:
    """Index of the frame of ``joint`` (the universe's frame 0 for joint 0)."""
    for i, f in enumerate(model.frames):
        if int(f.parentJoint) == joint and (joint == 0 or f.type == pin.FrameType.JOINT):
            return i
    return 0


def _name(text: str) -> str:
    """A geometry name that is one meshcat path element (meshcat splits paths at '/')."""
    return text.replace("/", "_")


def _capsule_placement(end: np.ndarray) -> pin.SE3:
    """Placement of a capsule from the origin to ``end`` [m]: centred halfway, its z axis along the segment."""
    axis = end / np.linalg.norm(end)
    rotation = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), axis).toRotationMatrix()
    return pin.SE3(rotation, 0.5 * end)


def _far_frame(model: pin.Model, joint: int) -> tuple[str, np.ndarray] | None:
    """The frame on ``joint`` farthest from its origin (a tip, a tool) and its position there [m], if not at it."""
    best: tuple[str, np.ndarray] | None = None
    for f in model.frames:
        if int(f.parentJoint) != joint or f.type == pin.FrameType.JOINT:
            continue
        p = np.array(f.placement.translation, dtype=float)
        if np.linalg.norm(p) > _TINY and (best is None or np.linalg.norm(p) >= np.linalg.norm(best[1])):
            best = (f.name, p)
    return best


def kinematic_shapes(model: pin.Model) -> pin.GeometryModel:
    """Capsules along the links and spheres at the joints, from the kinematic model alone.

    Every joint gets a sphere at its origin, attached to it. The link carried by a joint gets
    a capsule from that joint's origin to the origin of each child joint, attached to the
    carrying joint, so it moves with it (the universe's link, from the base to a first joint
    away from it, included); a joint that carries no further joint gets a capsule to its
    farthest frame (a tip, a tool), if that is away from it. The sizes follow the arm's reach
    R, the longest sum of those segment lengths from the base to a tip: capsule radius R/40,
    sphere radius R/25 (R = 0.1 m for a model with no lengths at all).

    Capsule ``shape_<parent>_to_<child>`` spans the segment from joint ``parent`` to joint (or
    frame) ``child``; sphere ``shape_<joint>`` sits at joint ``joint``.

    Args:
        model: the kinematic model (joint placements and frames) [m].

    Returns:
        A visual geometry model of coal capsules and spheres.
    """
    children: dict[int, list[int]] = {j: [] for j in range(model.njoints)}
    for j in range(1, model.njoints):
        children[int(model.parents[j])].append(j)
    segments: list[tuple[int, str, np.ndarray]] = []  # (carrying joint, far end's name, far end in its frame [m])
    reach_to = np.zeros(model.njoints)  # path length from the base to each joint's origin [m]
    for j in range(1, model.njoints):
        p = int(model.parents[j])
        end = np.array(model.jointPlacements[j].translation, dtype=float)
        reach_to[j] = reach_to[p] + np.linalg.norm(end)
        if np.linalg.norm(end) > _TINY:
            segments.append((p, model.names[j], end))
    reach = float(reach_to.max(initial=0.0))
    for j in range(1, model.njoints):
        far = None if children[j] else _far_frame(model, j)
        if far is not None:
            segments.append((j, far[0], far[1]))
            reach = max(reach, float(reach_to[j] + np.linalg.norm(far[1])))
    reach = reach if reach > _TINY else _DEFAULT_REACH
    link_radius, joint_radius = reach / 40.0, reach / 25.0

    geom = pin.GeometryModel()
    for parent, child, end in segments:
        obj = pin.GeometryObject(
            name=_name(f"shape_{model.names[parent]}_to_{child}"),
            parent_joint=parent,
            parent_frame=_joint_frame(model, parent),
            placement=_capsule_placement(end),
            collision_geometry=pin.coal.Capsule(link_radius, float(np.linalg.norm(end))),
        )
        obj.meshColor = LINK_COLOR.copy()
        geom.addGeometryObject(obj)
    for j in range(1, model.njoints):
        obj = pin.GeometryObject(
            name=_name(f"shape_{model.names[j]}"),
            parent_joint=j,
            parent_frame=_joint_frame(model, j),
            placement=pin.SE3.Identity(),
            collision_geometry=pin.coal.Sphere(joint_radius),
        )
        obj.meshColor = JOINT_COLOR.copy()
        geom.addGeometryObject(obj)
    return geom


def _load(model: pin.Model, copies: MeshCopies, kind: pin.GeometryType) -> tuple[pin.GeometryModel | None, str]:
    """The geometry of ``kind`` from the mesh copies, or None and why it does not load (its meshes are all found)."""
    printed: list[str] = []
    try:
        with native_output(1, printed):
            # every found mesh is named by its copy's absolute path: nothing else is searched
            return pin.buildGeomFromUrdfString(model, copies.urdf_text, kind, package_dirs=[str(copies.directory)]), ""
    except Exception as exc:  # coal's text, printed or raised, has a "message:" line naming the mesh
        text = str(exc).strip()
        for line in [*"".join(printed).splitlines(), *text.splitlines()]:
            if line.strip().startswith("message:"):
                return None, line.strip()[len("message:") :].strip()
        return None, text.splitlines()[0] if text else type(exc).__name__


def visual_geometry(
    model: pin.Model, copies: MeshCopies, *, robot: str = ""
) -> tuple[pin.GeometryModel, MeshFallbackWarning | None]:
    """The geometry to draw ``model`` with, from its URDF's mesh copies, and the warning of a stand-in (None: its own).

    The stand-in replaces the visuals when a visual mesh is missing, when they do not load,
    and when the URDF has none (an arm drawn as nothing would hide the run).

    Args:
        model: the full (unreduced) model built from the URDF.
        copies: the URDF's meshes, checked and copied (:func:`~cyclic_arm.robot.meshes.copy_meshes`).
        robot: the robot's name, for the warning.
    """
    survey = copies.survey
    first = survey.missing_visual[0] if survey.missing_visual else None
    if first is None:
        geom, why = _load(model, copies, pin.GeometryType.VISUAL)
        if geom is not None and geom.ngeoms > 0:
            return geom, None
        head = f"robot {robot!r}: " + (f"its visual geometry does not load ({why})" if geom is None else "no visuals")
    else:
        count = len(survey.missing_visual)
        more = f" (and {count - 1} more)" if count > 1 else ""
        where = ", ".join(str(r) for r in survey.roots)
        head = f"robot {robot!r}: visual mesh {first!r}{more} is not found under {where}"
    if survey.missing_collision:
        why = f"its collision mesh {survey.missing_collision[0]!r} is missing too"
    elif survey.collisions == 0:
        why = "it has no collision geometry"
    else:
        geom, why = _load(model, copies, pin.GeometryType.COLLISION)
        if geom is not None and geom.ngeoms > 0:
            for obj in geom.geometryObjects:  # URDF collisions carry no material: give them the links' colour
                obj.meshColor = LINK_COLOR.copy()
            message = f"{head}; drawing {DRAWN['collision']} instead"
            return geom, MeshFallbackWarning(message, robot=robot, missing=first, drawn="collision")
        why = f"its collision geometry does not load: {why}" if geom is None else "its collision geometry is empty"
    message = f"{head}; drawing {DRAWN['shapes']} instead ({why})"
    return kinematic_shapes(model), MeshFallbackWarning(message, robot=robot, missing=first, drawn="shapes")
