"""Optional constraint overlay: a surface and the normal force, as plain data.

The constrained scheme (Section 3) lives elsewhere; the viewer only needs to know what
to draw. A :class:`ConstraintOverlay` describes a plane (point and normal), a sphere
(centre and radius) or a line (point and direction) and, if given, the normal-force
series χ(t) aligned with the recorded trajectory. The force is drawn as an arrow at the
end effector: the reaction G(p)'χ along the surface's normals, of length ``force_scale``
per newton. :func:`overlay_for` builds one from a scenario's ``[constraint]`` geometry.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..checks import finite_vector, positive_number
from ..errors import ConfigError

__all__ = ["KINDS", "ConstraintOverlay", "frame_with_axis", "overlay_for"]


@dataclass(frozen=True)
class ConstraintOverlay:
    """A surface the end effector moves on, and the normal force it exerts.

    Attributes:
        point: a point of the plane, the sphere's centre or a point of the line, in the
            base frame [m].
        normal: the plane's normal, or the line's direction (need not be unit) [1];
            unused for a sphere.
        size: side of the square drawn for the plane, length of the line [m].
        force: normal force χ at the recorded trajectory's times [N], or None: (T,) for a
            plane or a sphere (a (T, 1) array, one constraint's column such as a hybrid
            run's ``chi``, is flattened), (T, 2) for a line (its two normal components).
        force_scale: arrow length per newton [m/N].
        color: RGB colour of the surface, 0xRRGGBB.
        kind: ``"plane"``, ``"sphere"`` or ``"line"``.
        radius: the sphere's radius [m] (a sphere only).
    """

    point: tuple[float, float, float]
    normal: tuple[float, float, float] | None = None
    size: float = 1.0
    force: np.ndarray | None = None
    force_scale: float = 0.01
    color: int = 0x88AACC
    kind: str = "plane"
    radius: float | None = None

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ConfigError(f"unknown surface kind {self.kind!r}; valid: {', '.join(KINDS)}", field="overlay.kind")
        finite_vector(self.point, 3, "overlay.point", unit="m", items="coordinates")
        if self.kind == "sphere":
            positive_number(self.radius, "overlay.radius", unit="m")  # None too: a sphere needs a radius
        else:
            n = finite_vector(self.normal if self.normal is not None else (), 3, "overlay.normal")
            if np.linalg.norm(n) < 1e-12:
                raise ConfigError(f"must be a non-zero 3-vector, got {self.normal!r}", field="overlay.normal")
        positive_number(self.size, "overlay.size", unit="m")
        positive_number(self.force_scale, "overlay.force_scale", unit="m/N")
        if self.force is not None:
            f = np.asarray(self.force, float)
            m = 2 if self.kind == "line" else 1
            if m == 1 and f.ndim == 2 and f.shape[1] == 1:
                f = f[:, 0]
            shape_ok = f.ndim == 1 if m == 1 else (f.ndim == 2 and f.shape[1] == 2)
            if not shape_ok or not np.all(np.isfinite(f)):
                want = "a (T,) or (T, 1)" if m == 1 else "a (T, 2)"
                raise ConfigError(f"must be {want} array of finite forces [N], got shape {f.shape}",
                                  field="overlay.force")
            object.__setattr__(self, "force", f)

    @property
    def unit_normal(self) -> np.ndarray:
        """The plane's unit normal, or the line's unit direction [1]."""
        n = np.asarray(self.normal, float)
        return n / np.linalg.norm(n)

    def plane_pose(self) -> np.ndarray:
        """4×4 pose whose z axis is the normal and whose origin is ``point``."""
        z = self.unit_normal
        return frame_with_axis(z, 2, np.asarray(self.point, float))

    def surface_pose(self) -> np.ndarray:
        """4×4 pose of the drawn surface.

        The plane's has its z axis along the normal, the sphere's sits at its centre, the
        line's has its y axis along the direction (meshcat's cylinders stand along y).
        """
        if self.kind == "plane":
            return self.plane_pose()
        if self.kind == "sphere":
            m = np.eye(4)
            m[:3, 3] = self.point
            return m
        return frame_with_axis(self.unit_normal, 1, np.asarray(self.point, float))

    def normals(self, p: np.ndarray) -> np.ndarray:
        """(m, 3) the rows of G(p), the unit normals of the surface at the end effector p [m].

        The reaction on the arm is G(p)'χ, so these rows turn χ [N] into the force drawn.
        """
        if self.kind == "plane":
            return self.unit_normal[None, :]
        if self.kind == "sphere":
            d = np.asarray(p, float) - np.asarray(self.point, float)
            rho = float(np.linalg.norm(d))
            return (d / rho)[None, :] if rho > 1e-12 else np.array([[0.0, 0.0, 1.0]])
        # the line's normals: an orthonormal pair orthogonal to its direction
        u, _, _ = np.linalg.svd(self.unit_normal[:, None])
        return u[:, 1:3].T

    def force_vector(self, p: np.ndarray, force) -> np.ndarray:
        """The reaction G(p)'χ [N] at the end effector p [m] for the normal force χ [N]."""
        chi = np.atleast_1d(np.asarray(force, float))
        return self.normals(p).T @ chi


#: The surfaces an overlay draws (the ``[constraint] kind`` values).
KINDS = ("plane", "sphere", "line")


def overlay_for(kind: str, geometry: dict, force: np.ndarray | None = None, *, size: float = 1.0,
                force_scale: float = 0.01) -> ConstraintOverlay:
    """The overlay of a ``[constraint]`` surface, from its geometry keys.

    Args:
        kind: ``"plane"`` (``normal``, ``offset``: n'p = offset), ``"sphere"`` (``center``,
            ``radius``) or ``"line"`` (``center``, ``direction``).
        geometry: the scenario's geometry values [m] (``ConstraintSpec.geometry``).
        force: the recorded normal force χ [N], (T, m) or (T,) (e.g. a hybrid run's ``chi``).
        size: side of the plane's square, length of the line [m].
        force_scale: arrow length per newton [m/N].
    """
    if kind == "plane":
        n = np.asarray(geometry["normal"], float)
        # the point of the plane nearest the base origin: n̂'p = offset (n̂ the unit normal, as
        # the constraint normalises it) with p along n̂
        point = n / np.linalg.norm(n) * float(geometry.get("offset", 0.0))
        return ConstraintOverlay(tuple(point), tuple(n), size=size, force=force, force_scale=force_scale)
    if kind == "sphere":
        return ConstraintOverlay(tuple(geometry["center"]), None, size=size, force=force, force_scale=force_scale,
                                 kind="sphere", radius=float(geometry["radius"]))
    if kind == "line":
        return ConstraintOverlay(tuple(geometry["center"]), tuple(geometry["direction"]), size=size, force=force,
                                 force_scale=force_scale, kind="line")
    raise ConfigError(f"unknown surface kind {kind!r}; valid: {', '.join(KINDS)}", field="constraint.kind")


def frame_with_axis(axis: np.ndarray, which: int, origin: np.ndarray) -> np.ndarray:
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
