"""Robot layer: a read-only wrapper around a Pinocchio model of a fixed-base arm.

This is the only room, together with the constraint layer, that talks to Pinocchio
for kinematics and dynamics. It provides the terms of the equation of motion (1),

    B(q) q̈ + c(q̇, q) + d = f,

with B from CRBA (symmetrised), c from the nonlinear effects (Coriolis, centripetal
and gravity), and forward/inverse dynamics through ABA/RNEA.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np
import pinocchio as pin

from .errors import RobotModelError, RobotNotFound

__all__ = ["BUNDLED_ROBOTS", "Robot", "available_robots", "check_mesh_paths", "load_robot"]

#: Robots shipped in ``urdf/`` with this package: name -> file name.
BUNDLED_ROBOTS: dict[str, str] = {"two_link_paper": "two_link_paper.urdf"}


def _bundled_urdf(name: str) -> Path:
    """Path of a bundled URDF [file], from the installed package or the source tree."""
    fname = BUNDLED_ROBOTS[name]
    try:
        path = Path(str(resources.files("cyclic_arm.urdf") / fname))
        if path.is_file():
            return path
    except ModuleNotFoundError:
        pass
    return Path(__file__).resolve().parent.parent / "urdf" / fname


def _example_robot_names() -> list[str]:
    """Names that example-robot-data can load."""
    from example_robot_data.robots_loader import ROBOTS

    return sorted(ROBOTS)


def available_robots() -> dict[str, list[str]]:
    """Robot names accepted by :func:`load_robot`, grouped by source."""
    return {"bundled": sorted(BUNDLED_ROBOTS), "example-robot-data": _example_robot_names()}


@dataclass
class Robot:
    """A fixed-base arm: Pinocchio model plus the data derived from it.

    Build it with :func:`load_robot`. The wrapper never mutates ``model``; simulation
    models with extra armature are copies (:meth:`simulation_model`).

    Attributes:
        name: robot name or URDF stem.
        model: the (possibly reduced) Pinocchio model; treat as read-only.
        urdf_path: URDF the model was built from, if any.
        package_dirs: directories that ``package://`` URIs resolve against.
        locked_joints: names of the joints locked in the reduced model.
    """

    name: str
    model: pin.Model
    urdf_path: Path | None = None
    package_dirs: tuple[str, ...] = ()
    locked_joints: tuple[str, ...] = ()
    _full_model: pin.Model | None = field(default=None, repr=False)
    _lock_ids: tuple[int, ...] = field(default=(), repr=False)
    _q_lock: np.ndarray | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        if self.model.nq != self.model.nv:
            raise RobotModelError(
                f"robot {self.name!r} has nq={self.model.nq} != nv={self.model.nv}; cyclic_arm "
                "supports revolute and prismatic joints only (lock or replace continuous, "
                "spherical and free-flyer joints)",
                field="robot",
            )
        if self.model.nv == 0:
            raise RobotModelError(f"robot {self.name!r} has no movable joint", field="robot")
        self.data = self.model.createData()
        b = self.mass_matrix(pin.neutral(self.model))
        if not np.all(np.isfinite(b)) or np.linalg.eigvalsh(b)[0] <= 1e-12 * max(1.0, np.abs(b).max()):
            raise RobotModelError(
                f"robot {self.name!r}: inertia matrix B(q) is singular at the neutral "
                "configuration (links with zero mass or inertia?)",
                field="robot",
            )

    # ----------------------------------------------------------------- structure
    @property
    def nv(self) -> int:
        """Number of joints (degrees of freedom) n."""
        return int(self.model.nv)

    @property
    def joint_names(self) -> list[str]:
        """Names of the movable joints, in velocity order."""
        return [self.model.names[j] for j in range(1, self.model.njoints)]

    @property
    def frame_names(self) -> list[str]:
        """Names of all frames of the model."""
        return [f.name for f in self.model.frames]

    @property
    def lower(self) -> np.ndarray:
        """Lower position limits [rad or m]."""
        return np.array(self.model.lowerPositionLimit, dtype=float)

    @property
    def upper(self) -> np.ndarray:
        """Upper position limits [rad or m]."""
        return np.array(self.model.upperPositionLimit, dtype=float)

    @property
    def velocity_limit(self) -> np.ndarray:
        """Velocity limits [rad/s or m/s]."""
        return np.array(self.model.velocityLimit, dtype=float)

    @property
    def effort_limit(self) -> np.ndarray:
        """Effort limits [N m or N]."""
        return np.array(self.model.effortLimit, dtype=float)

    def frame_id(self, frame: str) -> int:
        """Index of ``frame``; raises :class:`RobotNotFound` listing valid frames."""
        if not self.model.existFrame(frame):
            raise RobotNotFound(
                f"unknown frame {frame!r} on robot {self.name!r}; valid frames: "
                + ", ".join(self.frame_names),
                field="frame",
            )
        return int(self.model.getFrameId(frame))

    def joint_index(self, joint: str) -> int:
        """Velocity index of ``joint``; raises :class:`RobotNotFound` listing valid joints."""
        names = self.joint_names
        if joint not in names:
            raise RobotNotFound(
                f"unknown joint {joint!r} on robot {self.name!r}; valid joints: " + ", ".join(names),
                field="joint",
            )
        return int(self.model.joints[self.model.getJointId(joint)].idx_v)

    def neutral(self) -> np.ndarray:
        """Neutral configuration [rad or m]."""
        return np.array(pin.neutral(self.model))

    # ----------------------------------------------------------------- dynamics
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Inertia matrix B(q) [kg m²], symmetric, from CRBA (upper triangle mirrored)."""
        m = pin.crba(self.model, self.data, np.asarray(q, dtype=float))
        return np.triu(m) + np.triu(m, 1).T

    def nonlinear_effects(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """c(q̇, q) of (1): Coriolis, centripetal and gravity torques [N m]."""
        return np.array(pin.nonLinearEffects(self.model, self.data, q, v))

    def gravity_torque(self, q: np.ndarray) -> np.ndarray:
        """g(q): gravity torques [N m]."""
        return np.array(pin.computeGeneralizedGravity(self.model, self.data, q))

    def forward_dynamics(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Joint accelerations q̈ = B⁻¹(τ − c) [rad/s²], by ABA."""
        return np.array(pin.aba(self.model, self.data, q, v, tau))

    def inverse_dynamics(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Joint torques τ = B q̈ + c [N m], by RNEA."""
        return np.array(pin.rnea(self.model, self.data, q, v, a))

    # ---------------------------------------------------------------- kinematics
    def frame_position(self, q: np.ndarray, frame: str) -> np.ndarray:
        """Position of ``frame`` in the base frame [m]."""
        fid = self.frame_id(frame)
        pin.framesForwardKinematics(self.model, self.data, q)
        return np.array(self.data.oMf[fid].translation)

    def frame_jacobian(self, q: np.ndarray, frame: str) -> np.ndarray:
        """6×n Jacobian of ``frame`` in LOCAL_WORLD_ALIGNED (linear rows first) [m/rad, 1]."""
        fid = self.frame_id(frame)
        return np.array(
            pin.computeFrameJacobian(self.model, self.data, q, fid, pin.LOCAL_WORLD_ALIGNED)
        )

    # ---------------------------------------------------------------- derived
    def simulation_model(self, armature: np.ndarray | float = 0.0) -> pin.Model:
        """A copy of the model whose armature is raised by ``armature`` [kg m²].

        With ``armature = dt·D`` one ABA call solves (B + dt·D) Δv = dt (τ − c), i.e. the
        damping term −D q̇ treated implicitly (backward Euler) at no extra cost.
        """
        m = pin.Model(self.model)
        m.armature = np.array(m.armature) + np.broadcast_to(np.asarray(armature, float), (m.nv,))
        return m

    def visual_model(self) -> pin.GeometryModel:
        """Visual geometry of the (reduced) model, loaded on demand from the URDF."""
        if self.urdf_path is None:
            raise RobotModelError(f"robot {self.name!r} has no URDF to load visuals from")
        check_mesh_paths(self.urdf_path, self.package_dirs)
        full = self._full_model if self._full_model is not None else self.model
        geom = pin.buildGeomFromUrdf(
            full, str(self.urdf_path), pin.GeometryType.VISUAL, list(self.package_dirs)
        )
        if self._lock_ids:
            _, geom = pin.buildReducedModel(full, geom, list(self._lock_ids), self._q_lock)
        return geom


def check_mesh_paths(urdf: Path, package_dirs: tuple[str, ...]) -> list[Path]:
    """Resolve every mesh of ``urdf`` and refuse any that lies outside the allowed directories.

    ``package://pkg/rest`` resolves against each of ``package_dirs``; a relative path
    against the URDF's directory. The allowed roots are ``package_dirs`` and the URDF's
    directory: a ``..`` or an absolute path that escapes them raises
    :class:`RobotModelError`, so a description cannot make us read arbitrary files.

    Returns:
        The resolved mesh paths [files].
    """
    import xml.etree.ElementTree as ET

    roots = [Path(p).resolve() for p in package_dirs] + [urdf.parent.resolve()]
    try:
        tree = ET.parse(urdf)
    except ET.ParseError as exc:
        raise RobotModelError(f"cannot parse URDF {str(urdf)!r}: {exc}", field="robot.urdf") from exc
    found = []
    for mesh in tree.iter("mesh"):
        name = mesh.get("filename", "")
        if name.startswith("package://"):
            rel = name[len("package://") :]
            candidates = [Path(p) / rel for p in package_dirs]
        elif name.startswith("file://"):
            candidates = [Path(name[len("file://") :])]
        else:
            candidates = [urdf.parent / name]
        resolved = [c.resolve() for c in candidates]
        inside = [c for c in resolved if any(c.is_relative_to(r) for r in roots)]
        if not inside:
            raise RobotModelError(
                f"mesh {name!r} resolves outside the package directories "
                f"({', '.join(str(r) for r in roots)}); refusing to read it",
                field="robot.package_dirs",
            )
        found.append(next((c for c in inside if c.exists()), inside[0]))
    return found


def _build_model(urdf: Path) -> pin.Model:
    """Parse ``urdf`` into a Pinocchio model, turning parse failures into our error."""
    if not urdf.is_file():
        raise RobotNotFound(f"URDF file {str(urdf)!r} does not exist", field="robot.urdf")
    try:
        return pin.buildModelFromUrdf(str(urdf))
    except Exception as exc:  # Pinocchio raises ValueError/RuntimeError with C++ text
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise RobotModelError(f"cannot parse URDF {str(urdf)!r}: {first}", field="robot.urdf") from exc


def load_robot(
    source: str | Path,
    *,
    package_dirs: list[str | Path] | None = None,
    locked_joints: list[str] | tuple[str, ...] = (),
    gravity: bool = True,
) -> Robot:
    """Load an arm from a bundled name, an example-robot-data name, or a URDF path.

    Args:
        source: ``"two_link_paper"``, an example-robot-data name (``"ur5"``, ``"panda"``,
            …), or a path to a ``.urdf`` file.
        package_dirs: directories against which ``package://`` mesh URIs resolve
            (default: the URDF's parent directories).
        locked_joints: joints to lock at their neutral position (a reduced model),
            e.g. panda's fingers.
        gravity: keep the model's gravity (``True``) or set it to zero.

    Raises:
        RobotNotFound: unknown name (the message lists the valid ones), or missing file.
        RobotModelError: URDF that does not parse, or singular inertia.
    """
    src = str(source)
    pkg = tuple(str(p) for p in (package_dirs or ()))
    if src in BUNDLED_ROBOTS:
        urdf = _bundled_urdf(src)
        model, name = _build_model(urdf), src
        pkg = pkg or (str(urdf.parent),)
    elif src.endswith(".urdf") or Path(src).suffix == ".urdf" or "/" in src:
        urdf = Path(src).expanduser().resolve()
        model, name = _build_model(urdf), urdf.stem
        pkg = pkg or (str(urdf.parent), str(urdf.parent.parent))
    else:
        names = _example_robot_names()
        if src not in names:
            raise RobotNotFound(
                f"unknown robot {src!r}; bundled: {', '.join(sorted(BUNDLED_ROBOTS))}; "
                f"example-robot-data: {', '.join(names)}; or give a path to a .urdf file",
                field="robot.name",
            )
        import example_robot_data as erd

        wrapper = erd.load(src)
        model, name = wrapper.model, src
        urdf = Path(wrapper.urdf) if getattr(wrapper, "urdf", None) else None
        if urdf is not None:
            pkg = pkg or (str(urdf.parents[4]),)
    full = model
    lock_ids: tuple[int, ...] = ()
    q_lock = None
    if locked_joints:
        lock_ids = tuple(_joint_id(full, j, name) for j in locked_joints)
        q_lock = pin.neutral(full)
        model = pin.buildReducedModel(full, list(lock_ids), q_lock)
    if not gravity:
        model.gravity = pin.Motion.Zero()
    return Robot(
        name=name,
        model=model,
        urdf_path=urdf,
        package_dirs=pkg,
        locked_joints=tuple(locked_joints),
        _full_model=full if lock_ids else None,
        _lock_ids=lock_ids,
        _q_lock=q_lock,
    )


def _joint_id(model: pin.Model, joint: str, robot: str) -> int:
    """Joint id of ``joint`` in ``model``; raises RobotNotFound listing the valid joints."""
    if not model.existJointName(joint):
        valid = [model.names[j] for j in range(1, model.njoints)]
        raise RobotNotFound(
            f"cannot lock unknown joint {joint!r} on robot {robot!r}; valid joints: "
            + ", ".join(valid),
            field="robot.locked_joints",
        )
    return int(model.getJointId(joint))
