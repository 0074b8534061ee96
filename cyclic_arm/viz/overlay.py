"""Optional constraint overlay: a surface and the normal force, as plain data.

The constrained scheme (Section 3) lives elsewhere; the viewer only needs to know what
to draw. A :class:`ConstraintOverlay` describes a plane (point and normal) and, if
given, a normal-force series χ(t) aligned with the recorded trajectory, drawn as an
arrow along the normal at the end effector, of length ``force_scale·χ``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError

__all__ = ["ConstraintOverlay"]


@dataclass(frozen=True)
class ConstraintOverlay:
    """A plane the end effector moves on, and the normal force it exerts.

    Attributes:
        point: a point of the plane in the base frame [m].
        normal: the plane's normal (need not be unit) [1].
        size: side of the square drawn for the plane [m].
        force: (T,) normal force χ at the recorded trajectory's times [N], or None; a
            (T, 1) array (one constraint's column, e.g. a hybrid run's ``chi``) is
            flattened.
        force_scale: arrow length per newton [m/N].
        color: RGB colour of the plane, 0xRRGGBB.
    """

    point: tuple[float, float, float]
    normal: tuple[float, float, float]
    size: float = 1.0
    force: np.ndarray | None = None
    force_scale: float = 0.01
    color: int = 0x88AACC

    def __post_init__(self) -> None:
        p = np.asarray(self.point, float)
        n = np.asarray(self.normal, float)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ConfigError(f"must be 3 finite coordinates [m], got {self.point!r}", field="overlay.point")
        if n.shape != (3,) or not np.all(np.isfinite(n)) or np.linalg.norm(n) < 1e-12:
            raise ConfigError(f"must be a non-zero 3-vector, got {self.normal!r}", field="overlay.normal")
        if not (np.isfinite(self.size) and self.size > 0):
            raise ConfigError(f"must be > 0 m, got {self.size}", field="overlay.size")
        if not (np.isfinite(self.force_scale) and self.force_scale > 0):
            raise ConfigError(f"must be > 0 m/N, got {self.force_scale}", field="overlay.force_scale")
        if self.force is not None:
            f = np.asarray(self.force, float)
            if f.ndim == 2 and f.shape[1] == 1:
                f = f[:, 0]
            if f.ndim != 1 or not np.all(np.isfinite(f)):
                raise ConfigError(f"must be a (T,) or (T, 1) array of finite forces [N], got shape {f.shape}",
                                  field="overlay.force")
            object.__setattr__(self, "force", f)

    @property
    def unit_normal(self) -> np.ndarray:
        """The plane's unit normal [1]."""
        n = np.asarray(self.normal, float)
        return n / np.linalg.norm(n)

    def plane_pose(self) -> np.ndarray:
        """4×4 pose whose z axis is the normal and whose origin is ``point``."""
        z = self.unit_normal
        return _frame_with_axis(z, 2, np.asarray(self.point, float))


def _frame_with_axis(axis: np.ndarray, which: int, origin: np.ndarray) -> np.ndarray:
    """Homogeneous pose whose column ``which`` is the unit vector ``axis``."""
    helper = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    a = np.cross(axis, helper)
    a /= np.linalg.norm(a)
    b = np.cross(axis, a)
    cols = [a, b]
    cols.insert(which, axis)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2] = cols[0], cols[1], cols[2]
    if np.linalg.det(m[:3, :3]) < 0:
        m[:3, (which + 1) % 3] *= -1
    m[:3, 3] = origin
    return m
