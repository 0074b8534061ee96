r"""What a URDF must be before Pinocchio's parser sees it: a tree of bounded size, with numbers that parse.

urdfdom and Pinocchio's URDF parser trust their input. A kinematic loop, or a chain thousands
of links deep, sends the parser's recursion past the stack (the process dies with SIGSEGV);
and Pinocchio's ``Data`` holds tensors of nv × nv × nv entries, about 64·nv³ bytes
(64 MiB at nv = 100, 4 GiB at nv = 400), allocated when the model is first used. An
inertial value that does not parse (``izz="abc"``, ``"inf"``, ``"1e400"``) is not refused
either: urdfdom drops the whole ``<inertial>`` and the link loads with no mass, so the run
would use another robot than the file describes.

:func:`check_urdf` reads the parsed XML (:func:`~cyclic_arm.robot.urdf_xml.read_urdf`) and
refuses, naming the link or joint:

- more than :data:`MAX_LINKS` links or :data:`MAX_JOINTS` joints, or more than
  :data:`MAX_MOVING_JOINTS` joints that move;
- a structure that is not a tree: a link or joint name given twice, a joint whose parent or
  child is not a link, a link with two parent joints, no root or two roots, a loop (a link no
  walk from the root reaches);
- an ``<inertial>`` whose mass, origin or inertia does not parse to finite numbers, or a
  negative mass (an inertia that is not positive semi-definite is left alone: files from CAD
  exports carry slightly negative principal moments, tiago's antenna -3.5e-8 kg m²);
- a moving joint whose axis does not parse to finite numbers or is zero.
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from collections import deque

from ..errors import RobotModelError

__all__ = ["MAX_JOINTS", "MAX_LINKS", "MAX_MOVING_JOINTS", "check_urdf"]

#: Most links a URDF may have: Pinocchio's parser recurses once per link of a chain, and
#: 5 000 links overflow its stack; real arms and humanoids have fewer than 200.
MAX_LINKS = 1000
#: Most joints (fixed ones included): a tree of :data:`MAX_LINKS` links has one fewer.
MAX_JOINTS = MAX_LINKS - 1
#: Most joints that move (revolute, continuous, prismatic, floating, planar): Pinocchio's
#: ``Data`` takes about 64·nv³ bytes, 128 MiB here (example-robot-data's largest, tiago_dual, has 101).
MAX_MOVING_JOINTS = 128

#: A decimal number as urdfdom reads one; Python's float() would also take "1_0", "inf" and "nan".
_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")
#: Joint types with a degree of freedom (a fixed joint merges its child into its parent).
_MOVING = frozenset({"revolute", "continuous", "prismatic", "floating", "planar"})
#: Joint types whose ``<axis>`` urdfdom reads.
_AXIAL = frozenset({"revolute", "continuous", "prismatic", "planar"})
#: The inertia attributes of a URDF ``<inertia>``.
_INERTIA = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")


def _refuse(source: str, what: str) -> RobotModelError:
    return RobotModelError(f"URDF {source!r}: {what}", field="robot.urdf")


def _number(text: str | None, default: float | None = None) -> float | None:
    """``text`` as a finite float, ``default`` when absent, None when it is not a finite number.

    Leading blanks are read, trailing ones are not: urdfdom reads ``mass value="2.5 "`` as no mass.
    """
    if text is None:
        return default
    text = text.lstrip()
    if not _NUMBER.fullmatch(text):
        return None
    value = float(text)
    return value if math.isfinite(value) else None


def _vector(text: str | None, default: tuple[float, float, float]) -> tuple[float, ...] | None:
    """A URDF 3-vector (``"x y z"``) as finite floats, ``default`` when absent, None when it does not parse."""
    if text is None:
        return default
    parts = text.split()
    values = [_number(p) for p in parts]
    if len(values) != 3 or any(v is None for v in values):
        return None
    return tuple(float(v) for v in values)  # type: ignore[arg-type]


def _check_size(links: list[ET.Element], joints: list[ET.Element], source: str) -> None:
    if len(links) > MAX_LINKS:
        raise _refuse(source, f"has {len(links)} links, more than the {MAX_LINKS} this loader reads")
    if len(joints) > MAX_JOINTS:
        raise _refuse(source, f"has {len(joints)} joints, more than the {MAX_JOINTS} this loader reads")
    moving = sum(1 for j in joints if j.get("type") in _MOVING)
    if moving > MAX_MOVING_JOINTS:
        raise _refuse(
            source,
            f"has {moving} joints that move, more than {MAX_MOVING_JOINTS} (Pinocchio's data for n joints "
            "takes about 64 n^3 bytes); lock or remove joints",
        )


def _check_tree(links: list[ET.Element], joints: list[ET.Element], source: str) -> None:
    """Refuse anything but one tree: unique names, known links, one parent per link, one root, no loop."""
    names: list[str] = [str(link.get("name", "")) for link in links]
    if not names:
        raise _refuse(source, "has no <link>")
    seen: set[str] = set()
    for name in names:
        if not name:
            raise _refuse(source, "has a <link> without a name")
        if name in seen:
            raise _refuse(source, f"link {name!r} is defined twice")
        seen.add(name)
    parent_of: dict[str, str] = {}
    children: dict[str, list[str]] = {n: [] for n in names}
    joint_names: set[str] = set()
    for joint in joints:
        jname = str(joint.get("name", ""))
        if not jname:
            raise _refuse(source, "has a <joint> without a name")
        if jname in joint_names:
            raise _refuse(source, f"joint {jname!r} is defined twice")
        joint_names.add(jname)
        ends = {}
        for end in ("parent", "child"):
            tag = joint.find(end)
            link = tag.get("link") if tag is not None else None
            if not link:
                raise _refuse(source, f"joint {jname!r} has no <{end} link=...>")
            if link not in children:
                raise _refuse(source, f"joint {jname!r} names {end} link {link!r}, which is not a link of the file")
            ends[end] = link
        parent, child = ends["parent"], ends["child"]
        if parent == child:
            raise _refuse(source, f"joint {jname!r} joins link {child!r} to itself (a kinematic loop)")
        if child in parent_of:
            raise _refuse(
                source,
                f"link {child!r} is the child of two joints ({parent_of[child]!r} and {jname!r}): a kinematic "
                "loop, which a URDF tree cannot hold",
            )
        parent_of[child] = jname
        children[parent].append(child)
    roots = [n for n in names if n not in parent_of]
    if len(roots) != 1:
        if not roots:
            raise _refuse(source, "has no root link (every link is a joint's child): a kinematic loop")
        raise _refuse(
            source, f"has {len(roots)} root links ({', '.join(repr(r) for r in roots[:5])}), not one connected tree"
        )
    reached = {roots[0]}
    todo = deque([roots[0]])
    while todo:  # a walk, not a recursion: the depth of the chain must not matter here
        for child in children[todo.popleft()]:
            if child not in reached:
                reached.add(child)
                todo.append(child)
    lost = [n for n in names if n not in reached]
    if lost:
        raise _refuse(
            source, f"links {', '.join(repr(n) for n in lost[:5])} form a kinematic loop that the root does not reach"
        )


def _check_inertial(link: ET.Element, source: str) -> None:
    inertial = link.find("inertial")
    if inertial is None:
        return
    name = link.get("name")
    mass_tag = inertial.find("mass")
    raw = mass_tag.get("value") if mass_tag is not None else None
    mass = _number(raw)
    if mass is None:
        raise _refuse(source, f"link {name!r}: <mass value={raw!r}> is not a finite number")
    if mass < 0:
        raise _refuse(source, f"link {name!r}: <mass value={raw!r}> is negative")
    origin = inertial.find("origin")
    if origin is not None:
        for key in ("xyz", "rpy"):
            if _vector(origin.get(key), (0.0, 0.0, 0.0)) is None:
                raise _refuse(
                    source, f"link {name!r}: <inertial><origin {key}={origin.get(key)!r}> is not 3 finite numbers"
                )
    tag = inertial.find("inertia")
    if tag is None:
        return  # urdfdom refuses it with its own message
    for key in _INERTIA:
        if _number(tag.get(key), 0.0) is None:
            raise _refuse(source, f"link {name!r}: <inertia {key}={tag.get(key)!r}> is not a finite number")


def _check_axis(joint: ET.Element, source: str) -> None:
    if joint.get("type") not in _AXIAL:
        return
    tag = joint.find("axis")
    if tag is None:
        return  # urdfdom's default, (1, 0, 0)
    axis = _vector(tag.get("xyz"), (1.0, 0.0, 0.0))
    name = joint.get("name")
    if axis is None:
        raise _refuse(source, f"joint {name!r}: <axis xyz={tag.get('xyz')!r}> is not 3 finite numbers")
    if not any(axis):
        raise _refuse(source, f"joint {name!r}: <axis xyz={tag.get('xyz')!r}> is zero, so the joint has no direction")


def check_urdf(root: ET.Element, source: str) -> None:
    """Refuse a URDF that is not a tree of bounded size, or whose inertials and axes do not parse.

    Args:
        root: the ``<robot>`` element, as :func:`~cyclic_arm.robot.urdf_xml.read_urdf` parses it.
        source: the file, for the messages.

    Raises:
        RobotModelError: field ``robot.urdf``, naming the link or joint at fault.
    """
    links = root.findall("link")  # top-level only: a <transmission> holds <joint> elements too
    joints = root.findall("joint")
    _check_size(links, joints, source)
    _check_tree(links, joints, source)
    for link in links:
        _check_inertial(link, source)
    for joint in joints:
        _check_axis(joint, source)
