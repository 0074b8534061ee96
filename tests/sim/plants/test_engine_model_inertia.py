"""An inertia that breaks the triangle inequality: the engine's arm is repaired minimally, the controller's is not.

The URDF here is the bundled two-link arm with link 2's inertia made A + B < C (0.001, 0.002,
0.02 kg m²), turned by an ``rpy`` so that the repair has to keep principal axes that are not the
link's. MuJoCo refuses such a file ("inertia must satisfy A + B >= C"). Expected values come
from closed forms: the nearest point of the half-space A + B >= C lies at the distance
(C − A − B)/√3, along (1, 1, −1)/√3; the repaired matrix keeps its eigenvectors.
"""

from __future__ import annotations

import json
import warnings
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest

import cyclic_arm as ca
from cyclic_arm.cli.app import main
from cyclic_arm.robot.catalog import bundled_urdf
from cyclic_arm.sim.plants.engine_model import (
    InertiaRepairWarning,
    engine_urdf,
    inertia_repairs,
    reference_model,
    repair_inertias,
)

pytest.importorskip("mujoco")

#: principal moments of link 2 [kg m²]: A + B = 0.003 < C = 0.02
MOMENTS = (0.001, 0.002, 0.02)
RPY = (0.3, -0.4, 0.5)


def _bad_urdf(tmp_path, link: str = "link2"):
    """The bundled two-link arm with ``link``'s inertia replaced by R diag(MOMENTS) R', R from RPY."""
    root = ET.parse(bundled_urdf("two_link_paper")).getroot()
    el = next(e for e in root.findall("link") if e.get("name") == link)
    inertial = el.find("inertial")
    origin = inertial.find("origin")
    if origin is None:
        origin = ET.SubElement(inertial, "origin", {"xyz": "0 0 0"})
    origin.set("rpy", " ".join(repr(x) for x in RPY))
    # the inertia is given in the inertial frame: diagonal there, turned by a second rotation inside it
    inner = pin.rpy.rpyToMatrix(0.7, 0.1, -0.2)
    matrix = inner @ np.diag(MOMENTS) @ inner.T
    tag = inertial.find("inertia")
    for key, (i, j) in zip(
        ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"), ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)), strict=True
    ):
        tag.set(key, repr(float(matrix[i, j])))
    path = tmp_path / "bad_inertia.urdf"
    ET.ElementTree(root).write(path)
    return path, matrix


def _scenario_robot(tmp_path):
    path, matrix = _bad_urdf(tmp_path)
    return ca.load_robot(path), path, matrix


def test_the_repair_is_the_nearest_point_that_satisfies_the_triangle_inequality(tmp_path):
    _, path, matrix = _scenario_robot(tmp_path)
    root = ET.parse(path).getroot()
    (rep,) = repair_inertias(root)
    before, after = np.array(rep.before), np.array(rep.after)
    np.testing.assert_allclose(before, MOMENTS, rtol=1e-12)
    a, b, c = after
    assert a + b >= c  # satisfied
    gap = (MOMENTS[2] - MOMENTS[0] - MOMENTS[1]) / np.sqrt(3.0)  # distance to the half-space
    assert np.linalg.norm(after - before) == pytest.approx(gap, rel=1e-6)
    np.testing.assert_allclose((after - before) / np.linalg.norm(after - before), np.array([1, 1, -1]) / np.sqrt(3))
    # the principal axes are kept: the repaired matrix commutes with the original
    tag = next(e for e in root.findall("link") if e.get("name") == "link2").find("inertial/inertia")
    v = {k: float(tag.get(k)) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
    fixed = np.array([[v["ixx"], v["ixy"], v["ixz"]], [v["ixy"], v["iyy"], v["iyz"]], [v["ixz"], v["iyz"], v["izz"]]])
    np.testing.assert_allclose(fixed @ matrix, matrix @ fixed, atol=1e-15)
    np.testing.assert_allclose(np.linalg.eigvalsh(fixed), after, rtol=1e-10)


def test_an_inertia_that_satisfies_it_is_left_alone():
    root = ET.parse(bundled_urdf("two_link_paper")).getroot()
    before = ET.tostring(root)
    assert repair_inertias(root) == ()
    assert ET.tostring(root) == before


def test_mujoco_loads_the_repaired_arm_with_one_warning_naming_the_link(tmp_path):
    robot, _, _ = _scenario_robot(tmp_path)
    from cyclic_arm.sim.plants.mujoco import MuJoCoEngine

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        engine = MuJoCoEngine(robot, damping=1000.0, dt=1e-3)
    said = [w for w in caught if issubclass(w.category, InertiaRepairWarning)]
    assert len(said) == 1
    text = str(said[0].message)
    assert "'link2'" in text and "0.001" in text and "0.02" in text and "repaired" in text
    # the check at load passed against the repaired model; it differs from the URDF's by the repair
    assert engine.check_model() <= 1e-6
    repaired = reference_model(robot, inertia_repairs(robot))
    q = np.array([0.4, -0.7])
    b_urdf = pin.crba(robot.model, robot.model.createData(), q)
    b_fixed = pin.crba(repaired, repaired.createData(), q)
    assert np.abs(b_fixed - b_urdf).max() > 1e-4


def test_the_controller_keeps_the_urdf_inertia(tmp_path):
    robot, _, matrix = _scenario_robot(tmp_path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", InertiaRepairWarning)
        engine_urdf(robot, "MuJoCo")
    body = robot.model.inertias[robot.model.getJointId("joint2")]
    rot = pin.rpy.rpyToMatrix(*RPY)
    np.testing.assert_allclose(np.linalg.eigvalsh(body.inertia), np.linalg.eigvalsh(rot @ matrix @ rot.T), atol=1e-12)


@pytest.mark.hostile_api
def test_a_mismatch_says_it_compared_with_the_repaired_model(tmp_path):
    robot, _, _ = _scenario_robot(tmp_path)
    from cyclic_arm.sim.plants.engine_model import check_dynamics

    def urdf_model(q):  # an engine that kept the URDF's inertia: it differs from the repaired reference
        data = robot.model.createData()
        b = pin.crba(robot.model, data, q)
        return np.triu(b) + np.triu(b, 1).T, np.array(pin.computeGeneralizedGravity(robot.model, data, q))

    with pytest.raises(ca.RobotModelError, match="repaired inertias of 'link2'"):
        check_dynamics(robot, "MuJoCo", urdf_model)


def test_a_mujoco_run_converges_and_records_the_repair(tmp_path):
    path, _ = _bad_urdf(tmp_path)
    scenario = tmp_path / "s.toml"
    scenario.write_text(
        f"""
[robot]
urdf = "{path}"
[cycle]
points = [[0.7853981634, -0.7853981634], [0.7853981634, 0.0], [0.0, 0.0]]
durations = [1.0, 1.0, 1.0]
[controller]
eps = 1e-3
gain = 0.5
basis = "poly3"
[simulation]
cycles = 30
dt = 1e-3
initial_offset = [0.05, -0.05]
[plant]
engine = "mujoco"
"""
    )
    out = tmp_path / "out"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", InertiaRepairWarning)
        assert main(["run", str(scenario), "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    (rep,) = summary["inertia_repairs"]
    assert rep["link"] == "link2"
    np.testing.assert_allclose(rep["principal_before"], MOMENTS, rtol=1e-9)
    assert summary["final"]["position"] < 1e-6


def test_drake_loads_the_repaired_arm_and_its_check_passes(tmp_path):
    pytest.importorskip("pydrake")
    from cyclic_arm.sim.plants.drake import DrakeEngine

    robot, _, _ = _scenario_robot(tmp_path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        engine = DrakeEngine(robot, damping=1000.0, dt=1e-3)
    assert engine.check_model(samples=5, seed=2) <= 1e-6
