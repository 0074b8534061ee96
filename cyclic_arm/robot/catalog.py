"""Where robots come from: the bundled URDFs and the example-robot-data names, classified.

:func:`available_robots` tells which names are fixed-base arms that :func:`~cyclic_arm.robot.load_robot`
loads (continuous joints included), which load once some joints are locked (mimic joints,
joints that move no mass), and why the others are refused, without loading them.
"""

from __future__ import annotations

import os
from functools import cache
from importlib import resources
from pathlib import Path

from .joints import mimic_group, urdf_mimics
from .urdf_xml import read_urdf

__all__ = ["BUNDLED_ROBOTS", "LOCKS_GROUP", "available_robots", "bundled_urdf", "example_kind", "example_robot_names"]

BUNDLED_ROBOTS: dict[str, str] = {"two_link_paper": "two_link_paper.urdf"}


def bundled_urdf(name: str) -> Path:
    """Path of a bundled URDF [file], from the installed package or the source tree."""
    fname = BUNDLED_ROBOTS[name]
    try:
        path = Path(str(resources.files("cyclic_arm.urdf") / fname))
        if path.is_file():
            return path
    except ModuleNotFoundError:
        pass
    return Path(__file__).resolve().parent.parent.parent / "urdf" / fname


def example_robot_names() -> list[str]:
    """Names that example-robot-data can load."""
    from example_robot_data.robots_loader import ROBOTS

    return sorted(ROBOTS)


def _example_urdf(name: str) -> Path | None:
    """The URDF file an example-robot-data loader reads, found without loading it (None: none here)."""
    from example_robot_data.robots_loader import ROBOTS, getModelPath

    cls = ROBOTS[name]
    if not getattr(cls, "urdf_filename", ""):
        return None
    try:
        rel = os.path.join(cls.path, cls.urdf_subpath, cls.urdf_filename)
        base = cls.model_path if cls.model_path is not None else getModelPath(rel)
    except Exception:  # the package cannot locate it here: let load_robot tell
        return None
    path = Path(base) / rel
    return path if path.is_file() else None


@cache
def example_kind(name: str) -> str:
    """How example-robot-data describes ``name``, without loading it (a few ms, cached).

    ``"sdf"`` (an SDF file: not loadable with this Pinocchio), ``"floating"`` (its loader puts a
    free-flyer root joint: legged robots, humanoids, drones, floating-base arms), ``"locks"``
    (a fixed base that loads once some joints are locked, :func:`_example_locks`: mimic joints,
    joints that move no mass) or ``"arm"`` (a fixed base with revolute, continuous and
    prismatic joints: it loads as it is). The class attributes of the loader give the root
    joint; the URDF's joint types, ``<mimic>`` tags and link masses give the rest. Loading
    every model to ask it takes about 47 s for the 70 names, far too slow for a listing.
    """
    import xml.etree.ElementTree as ET

    from example_robot_data.robots_loader import ROBOTS

    cls = ROBOTS[name]
    if getattr(cls, "sdf_filename", "") and not getattr(cls, "urdf_filename", ""):
        return "sdf"
    if getattr(cls, "free_flyer", False):
        return "floating"
    path = _example_urdf(name)
    try:
        types = {j.get("type") for j in read_urdf(path).getroot().findall("joint")} if path else set()
    except (ET.ParseError, OSError):  # the file cannot be read here: let load_robot tell
        return "arm"
    if types & {"floating", "planar"}:
        return "floating"
    return "locks" if _example_locks(name) else "arm"


def _massless_joints(root) -> list[str]:
    """Movable joints of a parsed URDF whose child subtree has no mass: they make B(q) singular."""
    mass: dict[str, float] = {}
    for link in root.findall("link"):
        tag = link.find("inertial/mass")
        try:
            mass[str(link.get("name"))] = float(tag.get("value", 0.0)) if tag is not None else 0.0
        except ValueError:
            mass[str(link.get("name"))] = 0.0
    children: dict[str, list[str]] = {}
    joints = root.findall("joint")
    for j in joints:
        parent, child = j.find("parent"), j.find("child")
        if parent is not None and child is not None:
            children.setdefault(str(parent.get("link")), []).append(str(child.get("link")))

    def carried(link: str, seen: frozenset[str] = frozenset()) -> float:
        if link in seen:  # a malformed tree: the parser proper refuses it
            return 0.0
        return mass.get(link, 0.0) + sum(carried(c, seen | {link}) for c in children.get(link, ()))

    out = []
    for j in joints:
        child = j.find("child")
        if j.get("type") not in (None, "fixed") and child is not None and carried(str(child.get("link"))) <= 0.0:
            out.append(str(j.get("name")))
    return out


@cache
def _example_locks(name: str) -> str:
    """What ``name``'s URDF needs locked to load, as ``"lock j1, j2: why; ..."`` ('' when nothing).

    Mimic joints with their drivers (:mod:`.joints` says why they cannot move), and movable
    joints that move no mass (their column of B(q) is zero).
    """
    import xml.etree.ElementTree as ET

    path = _example_urdf(name)
    if path is None:
        return ""
    try:
        root = read_urdf(path).getroot()
    except (ET.ParseError, OSError):
        return ""
    movable = frozenset(str(j.get("name")) for j in root.findall("joint") if j.get("type") not in (None, "fixed"))
    parts = []
    mimic = mimic_group(urdf_mimics(path), movable)
    if mimic:
        parts.append(f"lock {', '.join(mimic)}: mimic joints")
    massless = [j for j in _massless_joints(root) if j not in mimic]
    if massless:
        parts.append(f"lock {', '.join(massless)}: {'they move' if len(massless) > 1 else 'it moves'} no mass")
    return "; ".join(parts)


#: the group of :func:`available_robots` for the arms that load once some of their joints are locked
LOCKS_GROUP = "example-robot-data, with joints locked"


def available_robots() -> dict[str, list[str]]:
    """Robot names of :func:`load_robot`'s sources, grouped by source and by what loads.

    ``bundled`` and ``example-robot-data``: fixed-base arms that load as they are (continuous
    joints included); :data:`LOCKS_GROUP`: those that load once the joints named are locked
    (``[robot] locked_joints``), ``name (lock j1, j2: why)``, for mimic joints and joints that
    move no mass; ``refused``: the other example-robot-data names, ``name (reason)``: floating
    base or SDF.
    """
    names = example_robot_names()
    why = {"floating": "floating base", "sdf": "SDF model"}
    kinds = {n: example_kind(n) for n in names}
    return {
        "bundled": sorted(BUNDLED_ROBOTS),
        "example-robot-data": [n for n in names if kinds[n] == "arm"],
        LOCKS_GROUP: [f"{n} ({_example_locks(n)})" for n in names if kinds[n] == "locks"],
        "refused": [f"{n} ({why[kinds[n]]})" for n in names if kinds[n] in why],
    }
