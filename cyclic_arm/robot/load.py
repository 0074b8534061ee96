"""Loading an arm: a bundled name, an example-robot-data name or a URDF path, into a :class:`Robot`.

urdfdom's own stderr lines are captured around the parse and folded into one error of ours.
"""

from __future__ import annotations

import os
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pinocchio as pin

from ..errors import RobotModelError, RobotNotFound
from .catalog import BUNDLED_ROBOTS, _bundled_urdf, _example_kind, _example_robot_names
from .model import Robot

__all__ = ["load_robot"]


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
            raise RobotModelError(
                f"robot {src!r} is an SDF model, which this Pinocchio build cannot load; give a URDF instead",
                field="robot.name",
            )
        printed: list[str] = []
        try:
            with _native_stderr(printed):
                wrapper = erd.load(src)
        except Exception as exc:  # ImportError for SDF, ValueError/RuntimeError from the C++ parsers
            reason = _native_reason("".join(printed)) or (str(exc).strip().splitlines() or [""])[0]
            raise RobotModelError(
                f"cannot load robot {src!r} from example-robot-data: {reason or type(exc).__name__}", field="robot.name"
            ) from exc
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
            raise RobotModelError(
                f"cannot lock {', '.join(locked_joints)} on robot {name!r}: {text}", field="robot.locked_joints"
            ) from exc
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
            f"cannot lock unknown joint {joint!r} on robot {robot!r}; valid joints: " + ", ".join(valid),
            field="robot.locked_joints",
        )
    return int(model.getJointId(joint))
