r"""Built-in constraints on a frame's origin p(q): plane, sphere and line (Section 3).

Each uses Pinocchio's frame kinematics (placements, LOCAL_WORLD_ALIGNED Jacobian J_p and
the classical acceleration p̈₀ = J̇_p q̇ at q̈ = 0), with rows normalised so that the
normal force χ is in newtons and points along the gradient of v:

* plane  v = n'p − offset                 (m = 1; unit normal n; χ > 0 pushes along n),
* sphere v = |p − c| − R                  (m = 1; χ > 0 pushes outwards),
* line   v = U'(p − c)                    (m = 2; U an orthonormal basis of the plane ⟂ d).

The frame constraints keep their own ``pin.Data``; the robot's model is never mutated.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..checks import finite_vector, is_number, positive_number
from ..errors import ConfigError
from ..robot import Robot
from .base import Constraint

__all__ = ["MAX_OFFSET", "FrameConstraint", "FrameLine", "FramePlane", "FrameSphere", "make_constraint"]

#: Largest plane offset [m]: far beyond any arm's reach; larger values overflow the projection.
MAX_OFFSET = 1e3


def _unit(vec, fld: str) -> np.ndarray:
    arr = finite_vector(vec, 3, fld, items="numbers")
    norm = float(np.linalg.norm(arr))
    if norm < 1e-12:
        raise ConfigError("must be a non-zero vector", field=fld)
    return arr / norm


def _point(vec, fld: str) -> np.ndarray:
    return finite_vector(vec, 3, fld, unit="m", items="numbers")


class FrameConstraint(Constraint):
    """Base of the frame-point constraints: v(q) = φ(p(q)) for a map φ: ℝ³ → ℝᵐ.

    Subclasses give φ(p), its gradient Φ(p) (m×3) and the second-order term
    ṗ'∇²φ ṗ; then ∂v/∂q = Φ J_p and drift = Φ p̈₀ + ṗ'∇²φ ṗ.

    Args:
        robot: the arm.
        frame: frame whose origin is constrained.
        m: number of rows.
    """

    def __init__(self, robot: Robot, frame: str, m: int) -> None:
        super().__init__(robot.nv, m)
        self.robot = robot
        self.frame = frame
        self.frame_index = robot.frame_id(frame)
        self._model = robot.model
        self._data = robot.model.createData()
        self._zero = np.zeros(robot.nv)

    # -- geometry of φ, implemented by subclasses
    def _phi(self, p: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def _grad(self, p: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def _curv(self, p: np.ndarray, pdot: np.ndarray) -> np.ndarray:
        """ṗ'∇²φ ṗ per row (zero for affine φ)."""
        return np.zeros(self.m)

    def affine(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(A (m×3), b (m,) [m]) with φ(p) = A p − b when φ is affine (plane, line), else None.

        Then ∂v/∂q = A J_p and the drift is A p̈₀: the simulator reads both from kinematics
        it has already computed (:mod:`cyclic_arm.constraint.kinematics`).
        """
        return None

    # -- kinematics
    def _position_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        model, data, fid = self._model, self._data, self.frame_index
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacement(model, data, fid)
        jp = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
        return np.array(data.oMf[fid].translation), np.array(jp)

    def frame_position(self, q: np.ndarray) -> np.ndarray:
        """p(q) [m] in the base frame."""
        return self._position_jacobian(np.asarray(q, float))[0]

    def position_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(p(q) [m], J_p(q) (3×n) [m/rad]) of the frame point, in the base frame's axes."""
        return self._position_jacobian(np.asarray(q, float))

    def normals(self, p: np.ndarray) -> np.ndarray:
        """∇φ(p) (m×3): the surface's unit normals at the point p [m] (the rows the force χ acts along)."""
        return self._grad(np.asarray(p, float))

    def value(self, q: np.ndarray) -> np.ndarray:
        """v(q) = φ(p(q)) [m], from one placement pass."""
        model, data, fid = self._model, self._data, self.frame_index
        pin.forwardKinematics(model, data, np.asarray(q, float))
        pin.updateFramePlacement(model, data, fid)
        return self._phi(np.array(data.oMf[fid].translation))

    def value_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(v(q), Φ J_p) from one Jacobian pass."""
        p, jp = self._position_jacobian(np.asarray(q, float))
        return self._phi(p), self._grad(p) @ jp

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """∂v/∂q = Φ J_p [m/rad]."""
        return self.value_jacobian(q)[1]

    def evaluate(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(v(q), ∂v/∂q, drift) from one Jacobian pass and one velocity/acceleration pass."""
        q = np.asarray(q, float)
        v = np.asarray(v, float)
        p, jp = self._position_jacobian(q)
        model, data, fid = self._model, self._data, self.frame_index
        pin.forwardKinematics(model, data, q, v, self._zero)
        acc0 = np.array(pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED).linear)
        grad = self._grad(p)
        pdot = jp @ v
        return self._phi(p), grad @ jp, grad @ acc0 + self._curv(p, pdot)

    def drift(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """(d/dt ∂v/∂q)·q̇ = Φ p̈₀ + ṗ'∇²φ ṗ, from one kinematics pass [m/s²]."""
        model, data, fid = self._model, self._data, self.frame_index
        pin.forwardKinematics(model, data, np.asarray(q, float), np.asarray(v, float), self._zero)
        pin.updateFramePlacement(model, data, fid)
        p = np.array(data.oMf[fid].translation)
        pdot = np.array(pin.getFrameVelocity(model, data, fid, pin.LOCAL_WORLD_ALIGNED).linear)
        acc0 = np.array(pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED).linear)
        return self._grad(p) @ acc0 + self._curv(p, pdot)


class FramePlane(FrameConstraint):
    r"""The frame origin on the plane n'p = offset: v = n'p − offset (m = 1).

    Args:
        robot: the arm; frame: constrained frame.
        normal: plane normal (normalised here); χ > 0 is a push along it.
        offset: signed distance of the plane from the base origin along n [m].
    """

    def __init__(self, robot: Robot, frame: str, normal, offset: float = 0.0) -> None:
        super().__init__(robot, frame, 1)
        self.normal = _unit(normal, "constraint.normal")
        if not is_number(offset) or not np.isfinite(offset) or abs(offset) > MAX_OFFSET:
            raise ConfigError(f"must be a finite number of at most {MAX_OFFSET:g} m in magnitude (a plane beyond "
                              f"any arm's reach), got {offset!r}", field="constraint.offset")
        self.offset = float(offset)
        self.name = f"plane n = {np.round(self.normal, 6).tolist()}, offset {self.offset:g} m (frame {frame!r})"

    def _phi(self, p: np.ndarray) -> np.ndarray:
        return np.array([self.normal @ p - self.offset])

    def _grad(self, p: np.ndarray) -> np.ndarray:
        return self.normal[None, :]

    def affine(self) -> tuple[np.ndarray, np.ndarray]:
        """(n', [offset]): v = n'p − offset."""
        return self.normal[None, :].copy(), np.array([self.offset])


class FrameSphere(FrameConstraint):
    r"""The frame origin on the sphere |p − c| = R: v = |p − c| − R (m = 1).

    Args:
        robot: the arm; frame: constrained frame.
        center: c [m]; radius: R > 0 [m].
    """

    def __init__(self, robot: Robot, frame: str, center, radius: float) -> None:
        super().__init__(robot, frame, 1)
        self.center = _point(center, "constraint.center")
        self.radius = positive_number(radius, "constraint.radius", unit="m")
        self.name = f"sphere c = {self.center.tolist()}, R = {self.radius:g} m (frame {frame!r})"

    def _phi(self, p: np.ndarray) -> np.ndarray:
        return np.array([np.linalg.norm(p - self.center) - self.radius])

    def _grad(self, p: np.ndarray) -> np.ndarray:
        d = p - self.center
        return (d / max(np.linalg.norm(d), 1e-300))[None, :]

    def _curv(self, p: np.ndarray, pdot: np.ndarray) -> np.ndarray:
        d = p - self.center
        rho = max(float(np.linalg.norm(d)), 1e-300)
        u = d / rho
        return np.array([(pdot @ pdot - (u @ pdot) ** 2) / rho])


class FrameLine(FrameConstraint):
    r"""The frame origin on the line c + t·d: v = U'(p − c), U (3×2) orthonormal ⟂ d (m = 2).

    Args:
        robot: the arm; frame: constrained frame.
        center: a point c of the line [m]; direction: d (normalised here).
    """

    def __init__(self, robot: Robot, frame: str, center, direction) -> None:
        super().__init__(robot, frame, 2)
        self.center = _point(center, "constraint.center")
        self.direction = _unit(direction, "constraint.direction")
        # orthonormal complement of d: the last two left singular vectors of d
        u, _, _ = np.linalg.svd(self.direction[:, None])
        self.U = u[:, 1:3]
        self.name = f"line c = {self.center.tolist()}, d = {np.round(self.direction, 6).tolist()} (frame {frame!r})"

    def _phi(self, p: np.ndarray) -> np.ndarray:
        return self.U.T @ (p - self.center)

    def _grad(self, p: np.ndarray) -> np.ndarray:
        return self.U.T

    def affine(self) -> tuple[np.ndarray, np.ndarray]:
        """(U', U'c): v = U'p − U'c."""
        return self.U.T.copy(), self.U.T @ self.center


def make_constraint(robot: Robot, kind: str, frame: str, **geometry) -> FrameConstraint:
    """A built-in constraint by name.

    ``"plane"`` takes normal and offset, ``"sphere"`` center and radius, ``"line"``
    center and direction.

    Raises:
        ConfigError: unknown kind or missing/extra geometry keys.
        RobotNotFound: unknown frame (the message lists the valid frames).
    """
    kinds = {"plane": (FramePlane, {"normal"}, {"offset"}), "sphere": (FrameSphere, {"center", "radius"}, set()),
             "line": (FrameLine, {"center", "direction"}, set())}
    if kind not in kinds:
        raise ConfigError(f"unknown constraint kind {kind!r}; valid: {', '.join(kinds)}", field="constraint.kind")
    cls, required, optional = kinds[kind]
    missing = sorted(required - set(geometry))
    if missing:
        raise ConfigError(f"a {kind} needs {', '.join(sorted(required))}", field=f"constraint.{missing[0]}")
    extra = sorted(set(geometry) - required - optional)
    if extra:
        raise ConfigError(f"not used by a {kind} (it takes {', '.join(sorted(required | optional))})",
                          field=f"constraint.{extra[0]}")
    return cls(robot, frame, **geometry)
