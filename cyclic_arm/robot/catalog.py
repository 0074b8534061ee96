"""Where robots come from: the bundled URDFs and the example-robot-data names, classified.

:func:`available_robots` tells which names are fixed-base arms that :func:`~cyclic_arm.robot.load_robot`
loads, and why the others are refused, without loading them.
"""

from __future__ import annotations

import os
from functools import cache
from importlib import resources
from pathlib import Path

__all__ = ["BUNDLED_ROBOTS", "available_robots"]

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
    return Path(__file__).resolve().parent.parent.parent / "urdf" / fname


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
    return {
        "bundled": sorted(BUNDLED_ROBOTS),
        "example-robot-data": [n for n in names if kinds[n] == "arm"],
        "refused": [f"{n} ({why[kinds[n]]})" for n in names if kinds[n] != "arm"],
    }
