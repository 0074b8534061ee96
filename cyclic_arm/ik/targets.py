r"""What a task-space cycle asks for: a frame's position [m], optionally its orientation.

Orientations are given as roll, pitch, yaw [rad] about the base frame's fixed x, y and z
axes, R = R_z(yaw) R_y(pitch) R_x(roll) (the URDF ``rpy`` convention).

A point on a plane n'p = offset may be given in the plane's own coordinates (u, w) [m]:
p = offset·n + u e₁ + w e₂, with e₁ the unit projection onto the plane of the first base
axis (x, or y when n is along x) and e₂ = n × e₁.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Pose", "plane_basis", "plane_point", "rpy_matrix"]


@dataclass(frozen=True)
class Pose:
    """A target of the IK: ``position`` [m] (3,) and ``rotation`` (3, 3) or None (position only)."""

    position: np.ndarray
    rotation: np.ndarray | None = None


def rpy_matrix(rpy) -> np.ndarray:
    """R = R_z(yaw) R_y(pitch) R_x(roll) for ``rpy`` = (roll, pitch, yaw) [rad]."""
    r, p, y = (float(a) for a in rpy)
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    return rz @ ry @ rx


def plane_basis(normal) -> tuple[np.ndarray, np.ndarray]:
    """(e₁, e₂): an orthonormal basis of the plane with unit normal ``normal`` (see the module)."""
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    axis = np.eye(3)[0] if abs(n[0]) < 0.9 else np.eye(3)[1]
    e1 = axis - (axis @ n) * n
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(n, e1)


def plane_point(normal, offset: float, uw) -> np.ndarray:
    """The point of the plane n'p = offset with plane coordinates ``uw`` = (u, w) [m]."""
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    e1, e2 = plane_basis(n)
    u, w = (float(a) for a in uw)
    return float(offset) * n + u * e1 + w * e2
