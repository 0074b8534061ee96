"""What every engine of a URDF arm shares: the URDF as an engine should load it, and the check at load.

An engine we do not own (MuJoCo, Drake) loads the robot's own URDF, read as Pinocchio read it
(:func:`~cyclic_arm.robot.urdf_xml.read_urdf`): locked joints fixed at their neutral value, no
visual or collision geometry (the arm's own contacts are off, as on our plant), and mimic
joints refused (neither engine's URDF import models them). At load, :func:`check_dynamics`
compares the engine's B(q) and g(q) with Pinocchio's at a few configurations within the limits.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Callable

import numpy as np
import pinocchio as pin

from ...errors import ConfigError, RobotModelError
from ...robot import Robot
from ...robot.urdf_xml import read_urdf

__all__ = ["MODEL_TOL", "check_dynamics", "engine_urdf"]

#: Largest admissible relative mismatch of B(q) and g(q) between an engine and Pinocchio.
MODEL_TOL = 1e-6


def engine_urdf(robot: Robot, engine: str) -> ET.Element:
    """The root of the robot's URDF as ``engine`` should import it (locked joints fixed, no geometry).

    Raises:
        ConfigError: field ``plant.engine``: no URDF, a URDF that cannot be read, or a mimic joint.
    """
    if robot.urdf_path is None:
        raise ConfigError(f"robot {robot.name!r} has no URDF for {engine} to load", field="plant.engine")
    try:
        root = read_urdf(robot.urdf_path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise ConfigError(f"{engine} cannot read {robot.urdf_path}: {exc}", field="plant.engine") from exc
    for link in root.iter("link"):
        for tag in ("visual", "collision"):
            for el in link.findall(tag):
                link.remove(el)
    locked = set(robot.locked_joints)
    for joint in root.iter("joint"):
        if joint.get("name") in locked:
            joint.set("type", "fixed")
            for tag in ("limit", "dynamics", "mimic", "axis", "calibration", "safety_controller"):
                for el in joint.findall(tag):
                    joint.remove(el)
        elif joint.find("mimic") is not None:
            raise ConfigError(f"joint {joint.get('name')!r} mimics another: the {engine} plant does not model that",
                              field="plant.engine")
    return root


def check_dynamics(robot: Robot, engine: str, mass_gravity: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
                   *, samples: int = 3, seed: int = 0) -> float:
    """The worst relative mismatch of the engine's B(q) and g(q) against Pinocchio's, at ``samples`` q.

    Args:
        robot: the arm the engine simulates (its Pinocchio model is the reference).
        engine: the engine's name, for the message.
        mass_gravity: q [rad] -> (B(q) [kg m²], g(q) [N m]) of the engine, in the robot's joint order.
        samples: configurations compared, uniform within the limits (clipped to ±π).
        seed: seed of their generator.

    Raises:
        RobotModelError: a mismatch above :data:`MODEL_TOL` (relative to the largest entry).
    """
    rng = np.random.default_rng(seed)
    lo, hi = np.maximum(robot.lower, -np.pi), np.minimum(robot.upper, np.pi)
    pdata = robot.model.createData()
    worst = 0.0
    for _ in range(samples):
        q = rng.uniform(lo, hi)
        b_eng, g_eng = mass_gravity(q)
        b_pin = pin.crba(robot.model, pdata, q)
        b_pin = np.triu(b_pin) + np.triu(b_pin, 1).T
        g_pin = np.array(pin.computeGeneralizedGravity(robot.model, pdata, q))
        err_b = float(np.abs(b_eng - b_pin).max() / max(np.abs(b_pin).max(), 1e-12))
        err_g = float(np.abs(g_eng - g_pin).max() / max(np.abs(g_pin).max(), 1.0))
        worst = max(worst, err_b, err_g)
        if err_b > MODEL_TOL or err_g > MODEL_TOL:
            raise RobotModelError(f"{engine}'s model of {robot.name!r} differs from Pinocchio's at q = "
                                  f"{np.round(q, 3).tolist()}: relative |ΔB| = {err_b:.3g}, |Δg| = {err_g:.3g} "
                                  f"(tolerance {MODEL_TOL:g})", field="plant.engine")
    return worst
