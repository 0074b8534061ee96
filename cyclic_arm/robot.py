"""Robot layer: a read-only wrapper around a Pinocchio model of a fixed-base arm.

This is the only room, together with the constraint layer, that talks to Pinocchio
for kinematics and dynamics. It provides the terms of the equation of motion (1),

    B(q) q̈ + c(q̇, q) + d = f,

with B from CRBA (symmetrised), c from the nonlinear effects (Coriolis, centripetal
and gravity), and forward/inverse dynamics through ABA/RNEA.
"""

from __future__ import annotations

import os
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from functools import cache
from importlib import resources
from pathlib import Path

import numpy as np
import pinocchio as pin

from .errors import ConfigError, RobotModelError, RobotNotFound

__all__ = ["BUNDLED_ROBOTS", "MeshPathError", "Robot", "available_robots", "check_mesh_paths", "load_robot"]


class MeshPathError(ConfigError, RobotModelError):
    """A mesh (or a texture it names) lies outside the directories a robot's meshes may be read from.

    A :class:`~cyclic_arm.errors.ConfigError` (the fix is a setting, ``[robot] package_dirs``) and,
    for callers that caught it before, a :class:`~cyclic_arm.errors.RobotModelError`.
    """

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


@cache
def _example_kind(name: str) -> str:
    """How example-robot-data describes ``name``, without loading it (a few ms, cached).

    ``"sdf"`` (an SDF file: not loadable with this Pinocchio), ``"floating"`` (its loader puts a
    free-flyer root joint: legged robots, humanoids, drones, floating-base arms), ``"continuous"``
    (a fixed base, but continuous joints with nq = 2 that :class:`Robot` refuses) or ``"arm"``
    (a fixed base with revolute/prismatic joints only: it loads). The class attributes of the
    loader give the root joint; the URDF's joint types give the rest. Loading every model to
    ask it takes about 47 s for the 70 names, far too slow for a listing.
    """
    import xml.etree.ElementTree as ET

    from example_robot_data.robots_loader import ROBOTS, getModelPath

    cls = ROBOTS[name]
    if getattr(cls, "sdf_filename", "") and not getattr(cls, "urdf_filename", ""):
        return "sdf"
    if getattr(cls, "free_flyer", False):
        return "floating"
    try:
        rel = os.path.join(cls.path, cls.urdf_subpath, cls.urdf_filename)
        base = cls.model_path if cls.model_path is not None else getModelPath(rel)
        types = {j.get("type") for j in ET.parse(os.path.join(base, rel)).getroot().iter("joint")}
    except Exception:  # the file cannot be read here: let load_robot tell
        return "arm"
    if types & {"floating", "planar"}:
        return "floating"
    return "continuous" if "continuous" in types else "arm"


def available_robots() -> dict[str, list[str]]:
    """Robot names of :func:`load_robot`'s sources, grouped by source and by what loads.

    ``bundled`` and ``example-robot-data`` (fixed-base arms that load); ``refused``: the other
    example-robot-data names, ``name (reason)``: floating base, continuous joints, or SDF.
    """
    names = _example_robot_names()
    why = {"floating": "floating base", "continuous": "continuous joints", "sdf": "SDF model"}
    kinds = {n: _example_kind(n) for n in names}
    return {"bundled": sorted(BUNDLED_ROBOTS),
            "example-robot-data": [n for n in names if kinds[n] == "arm"],
            "refused": [f"{n} ({why[kinds[n]]})" for n in names if kinds[n] != "arm"]}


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
        mesh_roots: the only directories meshes may be read from (empty: ``package_dirs`` and
            the URDF's directory); :func:`load_robot` narrows it to example-robot-data's own
            package directory for its robots.
    """

    name: str
    model: pin.Model
    urdf_path: Path | None = None
    package_dirs: tuple[str, ...] = ()
    locked_joints: tuple[str, ...] = ()
    mesh_roots: tuple[str, ...] = ()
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
        check_mesh_paths(self.urdf_path, self.package_dirs, roots=self.mesh_roots or None)
        full = self._full_model if self._full_model is not None else self.model
        geom = pin.buildGeomFromUrdf(
            full, str(self.urdf_path), pin.GeometryType.VISUAL, list(self.package_dirs)
        )
        if self._lock_ids:
            _, geom = pin.buildReducedModel(full, geom, list(self._lock_ids), self._q_lock)
        return geom


def _allowed_roots(urdf: Path, package_dirs: tuple[str, ...], roots: tuple[str, ...] | None) -> list[Path]:
    """The directories meshes may be read from, resolved: ``roots``, else ``package_dirs`` and the URDF's directory."""
    named = roots if roots is not None else (*package_dirs, str(urdf.parent))
    return [Path(p).expanduser().resolve() for p in named]


def _candidates(name: str, urdf: Path, package_dirs: tuple[str, ...]) -> list[Path]:
    """Where Pinocchio looks for the mesh URI ``name``, in its order.

    ``package://`` and ``model://`` search ``package_dirs``; ``file://`` and an absolute path
    are taken as they are; a relative path is searched in ``package_dirs`` (Pinocchio's rule)
    and, for the reader's sake, in the URDF's directory.
    """
    scheme, sep, rest = name.partition("://")
    if sep:
        if scheme in ("package", "model"):
            return [Path(p) / rest for p in package_dirs]
        if scheme == "file":
            return [Path(rest)]
        raise MeshPathError(f"mesh {name!r} of {str(urdf)!r} has a URI scheme {scheme!r} that is not read "
                            "(use package://, file:// or a path)", field="robot.package_dirs")
    if Path(name).is_absolute():
        return [Path(name)]
    return [Path(p) / name for p in package_dirs] + [urdf.parent / name]


def _dae_textures(dae: Path) -> list[Path]:
    """The image files a Collada mesh names (meshcat's viewer embeds them in the page), resolved.

    Read the way Pinocchio's meshcat viewer reads them: every ``init_from`` under
    ``library_images``, relative to the mesh's directory.
    """
    import xml.etree.ElementTree as ET

    try:
        lib = ET.parse(dae).find("{http://www.collada.org/2005/11/COLLADASchema}library_images")
    except (ET.ParseError, OSError):  # the viewer cannot parse it either, so embeds nothing
        return []
    if lib is None:
        return []
    found = [Path(e.text) for e in lib.iter() if "init_from" in e.tag and e.text]
    return [(p if p.is_absolute() else dae.parent / p).resolve() for p in found]


def _refuse(name: str, path: Path, urdf: Path, roots: list[Path], what: str = "mesh") -> MeshPathError:
    return MeshPathError(
        f"{what} {name!r} of {str(urdf)!r} is {str(path)!r}, outside the package directories "
        f"({', '.join(str(r) for r in roots)}); refusing to read it. To allow it, add its folder "
        f"{str(path.parent)!r} to [robot] package_dirs (load_robot(..., package_dirs=[...]))",
        field="robot.package_dirs",
    )


def check_mesh_paths(urdf: Path, package_dirs: tuple[str, ...], *, roots: tuple[str, ...] | None = None) -> list[Path]:
    """Resolve every mesh of ``urdf`` and refuse any that lies outside the allowed directories.

    The allowed roots are ``roots`` when given, else ``package_dirs`` and the URDF's own
    directory, and nothing above them: a mesh is read, and embedded in an exported HTML page,
    only from a directory the user or the loader named. Each place Pinocchio may take the
    mesh from (every ``package_dirs`` entry, in order) is resolved, symbolic links included,
    and must lie inside a root; so must the textures a Collada mesh names. A mesh found in
    none of those places is refused too, since Pinocchio would then search the ROS package
    paths of the environment.

    Returns:
        The resolved mesh paths [files], the one Pinocchio loads for each mesh.

    Raises:
        MeshPathError: a ``ConfigError`` (field ``robot.package_dirs``) naming the file and
            how to allow its folder.
        RobotModelError: the URDF does not parse.
    """
    import xml.etree.ElementTree as ET

    urdf = Path(urdf)
    allowed = _allowed_roots(urdf, tuple(package_dirs), roots)
    try:
        tree = ET.parse(urdf)
    except ET.ParseError as exc:
        raise RobotModelError(f"cannot parse URDF {str(urdf)!r}: {exc}", field="robot.urdf") from exc

    def inside(path: Path) -> bool:
        return any(path.is_relative_to(r) for r in allowed)

    found = []
    for elem in [*tree.iter("mesh"), *tree.iter("texture")]:
        name = elem.get("filename", "")
        if not name:
            continue
        what = "mesh" if elem.tag == "mesh" else "texture"
        candidates = [c.resolve() for c in _candidates(name, urdf, tuple(package_dirs))]
        existing = [c for c in candidates if c.is_file()]
        for c in existing or candidates:
            if not inside(c):
                raise _refuse(name, c, urdf, allowed, what)
        if not existing and what == "texture":  # the viewer does not read URDF textures: only a found one matters
            continue
        if not existing:
            raise MeshPathError(
                f"{what} {name!r} of {str(urdf)!r} is not found under the package directories "
                f"({', '.join(str(r) for r in allowed)}); add the folder that holds it to [robot] package_dirs",
                field="robot.package_dirs",
            )
        path = existing[0]
        if path.suffix.lower() == ".dae":
            for tex in _dae_textures(path):
                if not inside(tex):
                    raise _refuse(f"{name} -> texture", tex, urdf, allowed, what)
        if what == "mesh":
            found.append(path)
    return found


@contextmanager
def _native_stderr(sink: list[str]) -> Iterator[None]:
    """Capture what C++ code writes on file descriptor 2 during the block, into ``sink``.

    urdfdom reports a malformed joint with several ``Error: ... at line N in joint.cpp``
    lines written straight to the process's stderr, before Pinocchio raises; the caller
    then raises one error of ours instead. The descriptor is restored however the block ends.
    """
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield
        finally:
            sys.stderr.flush()
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            sink.append(tmp.read().decode(errors="replace"))


def _native_reason(text: str) -> str:
    """The first ``Error:`` line the C++ code printed, without its prefix ('' when none)."""
    for line in text.splitlines():
        line = line.strip()
        if line.startswith("Error:"):
            return line[len("Error:") :].strip()
    return ""


def _build_model(urdf: Path) -> pin.Model:
    """Parse ``urdf`` into a Pinocchio model, turning parse failures into our error.

    urdfdom's own stderr lines are captured; on failure the first of them is folded into
    the message (it names the offending joint), on success they are dropped.
    """
    if not urdf.is_file():
        raise RobotNotFound(f"URDF file {str(urdf)!r} does not exist", field="robot.urdf")
    printed: list[str] = []
    try:
        with _native_stderr(printed):
            return pin.buildModelFromUrdf(str(urdf))
    except Exception as exc:  # Pinocchio raises ValueError/RuntimeError with C++ text
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        reason = _native_reason("".join(printed))
        detail = f"{first} ({reason})" if reason and reason not in first else first
        raise RobotModelError(f"cannot parse URDF {str(urdf)!r}: {detail}", field="robot.urdf") from exc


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
        package_dirs: directories against which ``package://`` mesh URIs resolve, and from
            which meshes may be read (default: the URDF's own directory; for a bundled or
            example-robot-data robot, its package directory). No directory above those is
            searched unless named here.
        locked_joints: joints to lock at their neutral position (a reduced model),
            e.g. panda's fingers.
        gravity: keep the model's gravity (``True``) or set it to zero.

    Raises:
        RobotNotFound: unknown name (the message lists the valid ones), or missing file.
        RobotModelError: URDF that does not parse, or singular inertia.
    """
    src = str(source)
    pkg = tuple(str(p) for p in (package_dirs or ()))
    roots: tuple[str, ...] = ()
    if src in BUNDLED_ROBOTS:
        urdf = _bundled_urdf(src)
        model, name = _build_model(urdf), src
        pkg = pkg or (str(urdf.parent),)
    elif src.endswith(".urdf") or Path(src).suffix == ".urdf" or "/" in src:
        urdf = Path(src).expanduser().resolve()
        model, name = _build_model(urdf), urdf.stem
        pkg = pkg or (str(urdf.parent),)
    else:
        names = _example_robot_names()
        if src not in names:
            raise RobotNotFound(
                f"unknown robot {src!r}; bundled: {', '.join(sorted(BUNDLED_ROBOTS))}; "
                f"example-robot-data: {', '.join(names)}; or give a path to a .urdf file",
                field="robot.name",
            )
        import example_robot_data as erd

        kind = _example_kind(src)
        if kind == "sdf":
            raise RobotModelError(f"robot {src!r} is an SDF model, which this Pinocchio build cannot load; "
                                  "give a URDF instead", field="robot.name")
        printed: list[str] = []
        try:
            with _native_stderr(printed):
                wrapper = erd.load(src)
        except Exception as exc:  # ImportError for SDF, ValueError/RuntimeError from the C++ parsers
            reason = _native_reason("".join(printed)) or (str(exc).strip().splitlines() or [""])[0]
            raise RobotModelError(f"cannot load robot {src!r} from example-robot-data: "
                                  f"{reason or type(exc).__name__}", field="robot.name") from exc
        model, name = wrapper.model, src
        urdf = Path(wrapper.urdf) if getattr(wrapper, "urdf", None) else None
        if urdf is not None:
            # robots/<robot>/urdf/<file>.urdf under share/example-robot-data: package:// URIs name
            # example-robot-data, so they resolve against share/, but only the package is read
            named = pkg
            pkg = pkg or (str(urdf.parents[4]),)
            roots = (str(urdf.parents[3]), *named)
    full = model
    lock_ids: tuple[int, ...] = ()
    q_lock = None
    if locked_joints:
        lock_ids = tuple(_joint_id(full, j, name) for j in locked_joints)
        q_lock = pin.neutral(full)
        try:
            model = pin.buildReducedModel(full, list(lock_ids), q_lock)
        except Exception as exc:  # e.g. locking a floating root joint: "Several frames match the filter"
            text = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise RobotModelError(f"cannot lock {', '.join(locked_joints)} on robot {name!r}: {text}",
                                  field="robot.locked_joints") from exc
    if not gravity:
        model.gravity = pin.Motion.Zero()
    return Robot(
        name=name,
        model=model,
        urdf_path=urdf,
        package_dirs=pkg,
        locked_joints=tuple(locked_joints),
        mesh_roots=roots,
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
