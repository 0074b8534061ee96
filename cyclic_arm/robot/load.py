"""Loading an arm: a bundled name, an example-robot-data name or a URDF path, into a :class:`Robot`.

urdfdom's own stderr lines are captured around the parse and folded into one error of ours;
a xacro source is refused before it with the command that expands it. An arm from a file is
named after its URDF's ``<robot name>``, a bundled or example-robot-data arm after the name
asked for. The locked joints' names are checked before their mimic pairing.
Continuous joints are rewritten by the :class:`Robot` (after locking, so that a locked
continuous joint is fixed at its neutral (cos, sin) = (1, 0), i.e. θ = 0). Mimic joints are
read from the URDF and must be locked together with their drivers (see :mod:`.joints` for
why they cannot run free): a mimic joint is then fixed at a·q_driver + b, the driver at its
neutral value.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from collections.abc import Iterable
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import ConfigError, RobotModelError, RobotNotFound
from ..io import FileRefused, read_regular_file
from .capture import native_output
from .catalog import BUNDLED_ROBOTS, bundled_urdf, example_kind, example_robot_names
from .joints import Mimic, joint_coordinates, mimic_group, pinocchio_configuration, urdf_mimics
from .model import Robot
from .urdf_check import check_urdf
from .urdf_xml import MAX_URDF_BYTES, parse_urdf

__all__ = ["load_robot"]


def _native_reason(text: str) -> str:
    """The first ``Error:`` line the C++ code printed, without its prefix ('' when none)."""
    for line in text.splitlines():
        line = line.strip()
        if line.startswith("Error:"):
            return line[len("Error:") :].strip()
    return ""


#: a xacro element (``<xacro:macro``, ``<xacro:include`` …); the ``xmlns:xacro`` declaration alone
#: is no sign, since xacro's own output keeps it
_XACRO_TAG = re.compile(r"<\s*xacro:")
_COMMENT = re.compile(r"<!--.*?-->", re.DOTALL)


def _is_xacro(urdf: Path, text: str) -> bool:
    """Whether ``urdf``, whose content is ``text``, is a xacro source (a ``.xacro`` file, or xacro elements)."""
    if urdf.suffix == ".xacro":
        return True
    return bool(_XACRO_TAG.search(_COMMENT.sub("", text)))


def _read_urdf_bytes(urdf: Path) -> bytes:
    """The bytes of the URDF file ``urdf``, read once (what is checked is what Pinocchio parses).

    Raises:
        RobotNotFound: field ``robot.urdf``, the file does not exist.
        RobotModelError: field ``robot.urdf``, not a regular file (a directory, a FIFO, a device),
            too large, or unreadable.
    """
    try:
        return read_regular_file(urdf, limit=MAX_URDF_BYTES)
    except FileNotFoundError:
        raise RobotNotFound(f"URDF file {str(urdf)!r} does not exist", field="robot.urdf") from None
    except FileRefused as exc:
        raise RobotModelError(f"URDF {exc.path!r} {exc.reason}: give a URDF file", field="robot.urdf") from None
    except OSError as exc:
        raise RobotModelError(
            f"cannot read URDF {str(urdf)!r}: {exc.strerror or type(exc).__name__}", field="robot.urdf"
        ) from None


def _expanded_name(urdf: Path) -> str:
    """Where the expanded URDF of the xacro file ``urdf`` may go: ``arm.urdf.xacro``, ``arm.xacro`` -> ``arm.urdf``."""
    name = urdf.name.removesuffix(".xacro")
    if name == urdf.name:  # a .urdf that holds xacro: do not suggest overwriting it
        name = f"{urdf.stem}.expanded.urdf"
    elif not name.endswith(".urdf"):
        name += ".urdf"
    return str(urdf.with_name(name))


def _build_model(urdf: Path) -> pin.Model:
    """Parse ``urdf`` into a Pinocchio model, turning parse failures into our error.

    urdfdom's own stderr lines are captured; on failure the first of them is folded into
    the message (it names the offending joint), on success they are dropped. A xacro source
    is refused before parsing: urdfdom reads its macros as unknown tags and fails on the
    links they would have made (or builds a model without them), with no word of xacro.

    The file is read once; its XML is checked (:func:`~cyclic_arm.robot.urdf_check.check_urdf`:
    a tree of bounded size, inertials and axes that parse) and the same bytes go to Pinocchio,
    whose parser would crash on a loop or a very deep chain and read a bad inertial as none.

    Raises:
        RobotNotFound: field ``robot.urdf``, the file does not exist.
        RobotModelError: field ``robot.urdf``, not a regular file, a xacro file, a URDF that does
            not parse, or one :func:`~cyclic_arm.robot.urdf_check.check_urdf` refuses.
    """
    raw = _read_urdf_bytes(urdf)
    text = raw.decode("utf-8", errors="surrogateescape")
    if _is_xacro(urdf, text):
        raise RobotModelError(
            f"{str(urdf)!r} is a xacro file, not a URDF: expand it first, e.g. "
            f"`xacro {urdf} > {_expanded_name(urdf)}` (`pip install xacro` gives the command, without ROS), "
            "and load the URDF it writes",
            field="robot.urdf",
        )
    try:
        root = parse_urdf(text).getroot()
    except ET.ParseError as exc:
        raise RobotModelError(f"cannot parse URDF {str(urdf)!r}: {exc}", field="robot.urdf") from None
    check_urdf(root, str(urdf))
    printed: list[str] = []
    try:
        with native_output(2, printed):
            return pin.buildModelFromXML(raw)
    except Exception as exc:  # Pinocchio raises ValueError/RuntimeError with C++ text
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        reason = _native_reason("".join(printed))
        detail = f"{first} ({reason})" if reason and reason not in first else first
        raise RobotModelError(f"cannot parse URDF {str(urdf)!r}: {detail}", field="robot.urdf") from exc


def _locked_names(locked_joints: object) -> tuple[str, ...]:
    """``locked_joints`` as a tuple of names: ``None`` is none; one string is refused.

    A string is iterable, so ``"joint1"`` would otherwise be read as the joints ``j``, ``o``, …

    Raises:
        ConfigError: field ``robot.locked_joints``, not a list of names (``robot.locked_joints[i]``
            for an entry that is not a string).
    """
    if locked_joints is None:
        return ()
    if isinstance(locked_joints, (str, bytes)):
        raise ConfigError(
            f"must be a list of joint names, got the string {locked_joints!r}: write [{locked_joints!r}]",
            field="robot.locked_joints",
        )
    if not isinstance(locked_joints, Iterable):
        raise ConfigError(
            f"must be a list of joint names, got {type(locked_joints).__name__}", field="robot.locked_joints"
        )
    names = tuple(locked_joints)
    for i, n in enumerate(names):
        if not isinstance(n, str):
            raise ConfigError(f"must be a joint name, got {type(n).__name__} {n!r}", field=f"robot.locked_joints[{i}]")
    return names


def _urdf_robot_name(model: pin.Model, urdf: Path) -> str:
    """The ``<robot name>`` of the URDF ``model`` was parsed from, or the file's stem when it is empty."""
    name = str(model.name).strip()
    return name or urdf.stem


def load_robot(
    source: str | Path,
    *,
    package_dirs: list[str | Path] | None = None,
    locked_joints: list[str] | tuple[str, ...] | None = (),
    gravity: bool = True,
) -> Robot:
    """Load an arm from a bundled name, an example-robot-data name, or a URDF path.

    Args:
        source: ``"two_link_paper"``, an example-robot-data name (``"ur5"``, ``"panda"``,
            …), or a path to a ``.urdf`` file. An arm loaded from a file is named after the
            URDF's ``<robot name>`` (its file's stem when that is empty); a named one keeps the
            name asked for. A xacro file must be expanded into a URDF first.
        package_dirs: directories against which ``package://`` mesh URIs resolve, and from
            which meshes may be read (default: the URDF's own directory; for a bundled or
            example-robot-data robot, its package directory). No directory above those is
            searched unless named here.
        locked_joints: names of the joints to lock at their neutral position (a reduced
            model), e.g. panda's fingers; ``None`` or empty: none. A mimic joint must be
            locked with its driver, and is held at multiplier · q_driver + offset. Continuous
            joints left free run on their unwrapped angle, without position limits
            (:mod:`cyclic_arm.robot.joints`).
        gravity: keep the model's gravity (``True``) or set it to zero.

    Raises:
        RobotNotFound: unknown name or locked joint (the message lists the valid ones), or
            missing file.
        RobotModelError: URDF that does not parse, a xacro file, singular inertia, or a mimic
            joint not locked together with its driver (the message lists the joints to lock).
        ConfigError: ``locked_joints`` is not a list of names (e.g. one string).
    """
    locked = _locked_names(locked_joints)
    src = str(source)
    pkg = tuple(str(p) for p in (package_dirs or ()))
    roots: tuple[str, ...] = ()
    source_field = "robot.urdf"
    if src in BUNDLED_ROBOTS:
        urdf = bundled_urdf(src)
        model, name = _build_model(urdf), src
        pkg = pkg or (str(urdf.parent),)
    elif Path(src).suffix in (".urdf", ".xacro") or "/" in src:
        urdf = Path(src).expanduser().resolve()
        model = _build_model(urdf)
        name = _urdf_robot_name(model, urdf)
        pkg = pkg or (str(urdf.parent),)
    else:
        names = example_robot_names()
        if src not in names:
            raise RobotNotFound(
                f"unknown robot {src!r}; bundled: {', '.join(sorted(BUNDLED_ROBOTS))}; "
                f"example-robot-data: {', '.join(names)}; or give a path to a .urdf file",
                field="robot.name",
            )
        import example_robot_data as erd

        kind = example_kind(src)
        if kind == "sdf":
            raise RobotModelError(
                f"robot {src!r} is an SDF model, which this Pinocchio build cannot load; give a URDF instead",
                field="robot.name",
            )
        printed: list[str] = []
        try:
            with native_output(2, printed):
                wrapper = erd.load(src)
        except Exception as exc:  # ImportError for SDF, ValueError/RuntimeError from the C++ parsers
            reason = _native_reason("".join(printed)) or (str(exc).strip().splitlines() or [""])[0]
            raise RobotModelError(
                f"cannot load robot {src!r} from example-robot-data: {reason or type(exc).__name__}", field="robot.name"
            ) from exc
        model, name, source_field = wrapper.model, src, "robot.name"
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
    # every name is checked before the mimic pairs: a misspelt name would otherwise read as half
    # of a pair left free, and the message would not name the typo
    ids = tuple(_joint_id(full, j, name) for j in locked)
    mimics = _checked_mimics(full, urdf, locked, name, source_field)
    if locked:
        lock_ids = ids
        q_lock = _lock_configuration(full, mimics, name)
        try:
            model = pin.buildReducedModel(full, list(lock_ids), q_lock)
        except Exception as exc:  # e.g. locking a floating root joint: "Several frames match the filter"
            text = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise RobotModelError(
                f"cannot lock {', '.join(locked)} on robot {name!r}: {text}", field="robot.locked_joints"
            ) from exc
    if not gravity:
        model.gravity = pin.Motion.Zero()
    return Robot(
        name=name,
        model=model,
        urdf_path=urdf,
        package_dirs=pkg,
        locked_joints=locked,
        mesh_roots=roots,
        _full_model=full if lock_ids else None,
        _lock_ids=lock_ids,
        _q_lock=q_lock,
    )


def _checked_mimics(
    model: pin.Model, urdf: Path | None, locked: tuple[str, ...], robot: str, source_field: str
) -> tuple[Mimic, ...]:
    """The URDF's mimic tags on joints of ``model``; refused unless each such joint is locked with its driver.

    A mimic joint that ran free would move independently of its driver (Pinocchio parses it
    as an ordinary joint without its ``mimic`` flag, and its ABA cannot run one with it), so
    the only mimic joints accepted are fixed ones: locked, with the driver locked too, or
    alone when the tag names a driver that is not a joint of the model.

    Raises:
        RobotModelError: field ``source_field`` when mimic joints are free, ``robot.locked_joints``
            when only part of a mimic pair is locked; the message lists the joints to lock.
    """
    if urdf is None:
        return ()
    joints = frozenset(model.names[j] for j in range(1, model.njoints))
    mimics = tuple(m for m in urdf_mimics(urdf) if m.joint in joints)
    if not mimics:
        return ()
    lock = sorted(mimic_group(mimics, joints), key=lambda n: int(model.getJointId(n)))
    todo = "locked_joints = [" + ", ".join(f'"{n}"' for n in lock) + "]"
    held = set(locked)
    for m in mimics:
        free_driver = m.driver in joints and m.driver not in held
        if m.joint in held and not free_driver:
            if not (np.isfinite(m.multiplier) and np.isfinite(m.offset)):
                raise RobotModelError(
                    f"joint {m.joint!r} of robot {robot!r}: its <mimic> multiplier and offset must be numbers",
                    field=source_field,
                )
            continue
        driver = repr(m.driver) if m.driver in joints else f"{m.driver!r}, which is not a joint of the URDF"
        why = (
            "a mimic joint cannot move here: Pinocchio's ABA, which every simulation step uses, does not "
            "support mimic joints, and parsed as an ordinary joint it would move independently of its driver"
        )
        if m.joint in held or m.driver in held:
            raise RobotModelError(
                f"joint {m.joint!r} of robot {robot!r} mimics {driver}: lock the mimic joint and "
                f"its driver together: {todo}",
                field="robot.locked_joints",
            )
        raise RobotModelError(
            f"joint {m.joint!r} of robot {robot!r} mimics {driver}; {why}; lock them: {todo}", field=source_field
        )
    return mimics


def _mimic_order(mimics: tuple[Mimic, ...], robot: str) -> list[Mimic]:
    """``mimics`` with each one after the mimic that gives its driver its value (a chain in any file order).

    Raises:
        RobotModelError: field ``robot.urdf``, mimics that follow each other round a loop.
    """
    by_joint = {m.joint: m for m in mimics}
    done: set[str] = set()
    out: list[Mimic] = []
    for m in mimics:
        chain: list[Mimic] = []
        node: Mimic | None = m
        while node is not None and node.joint not in done:  # walk up to a driver that is no pending mimic
            if node in chain:
                loop = " -> ".join(repr(x.joint) for x in [*chain[chain.index(node) :], node])
                raise RobotModelError(
                    f"robot {robot!r}: its <mimic> tags form a loop ({loop}): no joint drives them", field="robot.urdf"
                )
            chain.append(node)
            node = by_joint.get(node.driver)
        for x in reversed(chain):
            done.add(x.joint)
            out.append(x)
    return out


def _lock_configuration(model: pin.Model, mimics: tuple[Mimic, ...], robot: str = "") -> np.ndarray:
    """Where the locked joints are held: the neutral configuration, mimic joints at a·q_driver + b.

    In joint coordinates (a continuous joint's neutral (1, 0) is θ = 0), back in ``model``'s own.
    Every driver in ``mimics`` is locked too (:func:`_checked_mimics`), so at its neutral value,
    or at its own mimic value when it mimics another joint: a chain is solved driver first,
    whatever the order of its tags in the file.
    """
    q = pin.neutral(model)
    if not mimics:
        return q
    theta = joint_coordinates(model, q)
    for m in _mimic_order(mimics, robot):
        driver = theta[model.joints[model.getJointId(m.driver)].idx_v] if model.existJointName(m.driver) else 0.0
        theta[model.joints[model.getJointId(m.joint)].idx_v] = m.multiplier * driver + m.offset
    return pinocchio_configuration(model, theta)


def _joint_id(model: pin.Model, joint: str, robot: str) -> int:
    """Joint id of ``joint`` in ``model``; raises RobotNotFound listing the valid joints."""
    if not model.existJointName(joint):
        valid = [model.names[j] for j in range(1, model.njoints)]
        raise RobotNotFound(
            f"cannot lock unknown joint {joint!r} on robot {robot!r}; valid joints: " + ", ".join(valid),
            field="robot.locked_joints",
        )
    return int(model.getJointId(joint))
