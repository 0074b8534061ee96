"""A payload: a point mass carried by a frame of the arm, so that the plant can differ from the controller's model.

:func:`with_payload` returns a new :class:`Robot` whose link inertia includes the payload; the
controller keeps the nominal robot, the plant runs on the loaded one, and the gap between the
two is the model error a robustness study needs. The payload is a point: mass and centre of
mass only, no rotational inertia of its own.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..checks import finite_vector, number, string
from ..errors import ConfigError
from .model import Robot

__all__ = ["Payload", "payload_frame", "with_payload"]

#: How many valid frames an unknown-frame message names.
_SHOWN = 8


@dataclass(frozen=True)
class Payload:
    """A point mass fixed to a frame of the arm.

    Attributes:
        frame: name of the frame that carries it (e.g. ``"tool0"``).
        mass: its mass [kg], finite and >= 0 (0: no payload).
        com: its centre of mass, expressed in ``frame`` [m].

    Raises:
        ConfigError: a bad value, naming its field (``plant.payload.frame``, ``.mass`` or ``.com``).
    """

    frame: str
    mass: float
    com: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        string(self.frame, "plant.payload.frame")
        mass = number(self.mass, "plant.payload.mass")
        if mass < 0:
            raise ConfigError(f"must be >= 0 [kg], got {self.mass!r}", field="plant.payload.mass")
        com = finite_vector(self.com, 3, "plant.payload.com", unit="m")
        # frozen: the normalised values go in through object.__setattr__
        object.__setattr__(self, "mass", mass)
        object.__setattr__(self, "com", tuple(float(c) for c in com))

    def summary(self) -> dict:
        """The payload as plain JSON values: ``{"frame", "mass" [kg], "com" [m]}``."""
        return {"frame": self.frame, "mass": self.mass, "com": list(self.com)}


def payload_frame(robot: Robot, payload: Payload) -> pin.Frame:
    """The frame of ``robot`` that carries ``payload``, checked to be one that moves.

    Raises:
        ConfigError: field ``plant.payload.frame``: an unknown frame (the message names some
            valid ones), or a frame fixed to the base.
    """
    model = robot.model
    if not model.existFrame(payload.frame):
        moving = [f.name for f in model.frames if f.parentJoint != 0 and f.type == pin.FrameType.BODY]
        # the distal links are where a payload usually goes: name those
        shown = ", ".join(moving[-_SHOWN:])
        more = "…, " if len(moving) > _SHOWN else ""
        raise ConfigError(
            f"unknown frame {payload.frame!r} on robot {robot.name!r}; frames that can carry it include: {more}{shown}",
            field="plant.payload.frame",
        )
    frame = model.frames[model.getFrameId(payload.frame)]
    if frame.parentJoint == 0:
        raise ConfigError(
            f"frame {payload.frame!r} of robot {robot.name!r} is fixed to the base: it carries no load",
            field="plant.payload.frame",
        )
    return frame


def with_payload(robot: Robot, payload: Payload) -> Robot:
    """A new robot like ``robot`` whose frame ``payload.frame`` carries ``payload``.

    The point mass is added to the inertia of the body of the frame's parent joint,
    ``inertias[j] += placement.act(Inertia(m, com, 0))``, in a copy of the model: ``robot``
    and its model are not changed. Everything else (URDF, package directories, locked
    joints, limits, armature, gravity) is that of ``robot``; the name gains ``+payload``.

    Args:
        robot: the nominal arm.
        payload: the point mass and where it sits.

    Returns:
        The loaded arm, a separate :class:`Robot` with its own Pinocchio model and data.

    Raises:
        ConfigError: field ``plant.payload.frame``: unknown frame, or a frame fixed to the base.
    """
    frame = payload_frame(robot, payload)
    # the model as given (continuous joints as (cos, sin)): the new Robot rewrites it again,
    # so that it knows its continuous joints; joint ids and frames are the same in both
    model = pin.Model(robot.original_model)
    if payload.mass > 0:
        # skipped at zero mass: Pinocchio's += rescales the lever by m/(m + 0), not always exactly 1
        point = pin.Inertia(payload.mass, np.array(payload.com), np.zeros((3, 3)))
        j = frame.parentJoint
        model.inertias[j] = model.inertias[j] + frame.placement.act(point)
    # replace() keeps every other field (URDF, locked joints, the full model for visuals)
    q_lock = None if robot._q_lock is None else np.array(robot._q_lock)
    return dataclasses.replace(robot, name=f"{robot.name}+payload", model=model, _q_lock=q_lock)
