"""A payload on the MuJoCo plant: the point mass of :func:`~cyclic_arm.robot.payload.with_payload` as a welded body.

MuJoCo imports the URDF link by link, so the payload goes on the body of the link that
Pinocchio's frame hangs from: the child link of the frame's parent joint, whose frame is that
joint's frame in Pinocchio. The new body sits at the frame's placement in that link, has no
joint (welded) and carries the mass at ``com``, with zero rotational inertia: a point mass, as
in Pinocchio, so B(q) and g(q) of the two engines agree to rounding. MuJoCo accepts the zero
inertia of a body without a joint, so no tiny positive inertia is needed (it would only add
its own error). MuJoCo is optional: it is imported inside the functions.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np

from ...errors import ConfigError
from ...robot import Robot
from ...robot.payload import Payload, payload_frame

__all__ = ["PAYLOAD_BODY", "attach_payload", "payload_body"]

#: Name of the body that carries the payload in MuJoCo's model.
PAYLOAD_BODY = "cyclic_arm_payload"


def payload_body(robot: Robot, payload: Payload, xml: str) -> tuple[str, np.ndarray, np.ndarray]:
    """Where the payload goes in MuJoCo's model of ``robot``: link body and the frame's placement in it.

    Args:
        robot: the nominal arm (its URDF is the one MuJoCo loads).
        payload: the payload; only its frame is used here.
        xml: the URDF text MuJoCo loads (:func:`~.mujoco.mujoco_xml`).

    Returns:
        ``(link, translation, rotation)``: the name of the URDF link (MuJoCo's body) that is the
        child of the frame's parent joint, and the frame's placement in that link, translation
        (3,) [m] and rotation matrix (3, 3).

    Raises:
        ConfigError: field ``plant.payload.frame``: unknown frame, a frame fixed to the base, or
            a URDF without that joint's child link; ``plant.engine`` for a robot without a URDF.
    """
    frame = payload_frame(robot, payload)
    joint = robot.model.names[frame.parentJoint]
    link = next((j.find("child").get("link") for j in ET.fromstring(xml).iter("joint")
                 if j.get("name") == joint and j.find("child") is not None), None)
    if link is None:
        raise ConfigError(f"the URDF of {robot.name!r} has no child link of joint {joint!r}",
                          field="plant.payload.frame")
    # Pinocchio's joint frame is the URDF child link's frame, so the placement carries over as is
    return link, np.array(frame.placement.translation), np.array(frame.placement.rotation)


def attach_payload(spec, body_name: str, placement_translation, placement_rotation, payload: Payload) -> None:
    """Add the payload to a ``mujoco.MjSpec`` as a welded child body of ``body_name``.

    The child body's frame is the payload frame (``placement_translation`` [m] and
    ``placement_rotation`` (3, 3) in the parent body); its mass ``payload.mass`` [kg] sits at
    ``payload.com`` [m] in that frame, with no rotational inertia. It has no joint and no geom.
    A zero mass still adds the body, which then changes no dynamics.

    Args:
        spec: the ``mujoco.MjSpec`` to change (before ``compile()``).
        body_name: MuJoCo body of the link the frame hangs from (:func:`payload_body`).
        placement_translation: frame position in that body (3,) [m].
        placement_rotation: frame orientation in that body, a rotation matrix (3, 3).
        payload: the point mass.

    Raises:
        ConfigError: field ``plant.payload.frame``: no body ``body_name`` in ``spec``, or it
            already carries a payload.
    """
    import mujoco

    parent = spec.body(body_name)
    if parent is None:
        raise ConfigError(f"MuJoCo's model has no body {body_name!r}", field="plant.payload.frame")
    if spec.body(PAYLOAD_BODY) is not None:
        raise ConfigError(f"MuJoCo's model already has a body {PAYLOAD_BODY!r}", field="plant.payload.frame")
    pos = np.asarray(placement_translation, dtype=float).reshape(3)
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.asarray(placement_rotation, dtype=float).reshape(9))
    # explicitinertial: these mass properties are the body's, whatever the compiler infers from geoms
    parent.add_body(name=PAYLOAD_BODY, pos=pos, quat=quat, mass=payload.mass, ipos=list(payload.com),
                    inertia=[0.0, 0.0, 0.0], explicitinertial=1)
