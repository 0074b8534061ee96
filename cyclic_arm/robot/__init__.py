"""Robot layer: fixed-base arms as read-only Pinocchio models.

This is the only room, together with the constraint layer, that talks to Pinocchio for
kinematics and dynamics. :mod:`.catalog` says which robots exist, :mod:`.load` builds them,
:mod:`.model` is the :class:`Robot` itself, :mod:`.urdf_check` refuses a URDF that is not a
tree of bounded size or whose inertials do not parse (before Pinocchio's parser sees it),
:mod:`.meshes` guards the files its visuals may read (and copies them once, from the checked
descriptors, for the viewers to load) and :mod:`.payload` makes a copy that carries a point mass.
"""

from .catalog import BUNDLED_ROBOTS, available_robots
from .load import load_robot
from .meshes import MeshPathError, check_mesh_paths
from .model import Robot
from .payload import Payload, with_payload

__all__ = [
    "BUNDLED_ROBOTS",
    "MeshPathError",
    "Payload",
    "Robot",
    "available_robots",
    "check_mesh_paths",
    "load_robot",
    "with_payload",
]
