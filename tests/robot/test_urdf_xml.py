"""URDFs with extensions under undeclared prefixes (the UR e-series' ``drake:`` tags) load on every path."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest

import cyclic_arm as ca
from cyclic_arm.robot.catalog import bundled_urdf
from cyclic_arm.robot.meshes import survey_meshes
from cyclic_arm.robot.urdf_xml import read_urdf


@pytest.fixture()
def drake_urdf(tmp_path):
    """The paper's arm with a ``drake:`` element and attribute, the prefix never declared (as UR's files)."""
    text = bundled_urdf("two_link_paper").read_text()
    text = text.replace("</robot>", '  <drake:collision_filter_group name="arm"><drake:member link="link1"/>'
                                    "</drake:collision_filter_group>\n</robot>")
    text = text.replace('<joint name="joint1"', '<joint drake:ignore="true" name="joint1"', 1)
    path = tmp_path / "arm_drake.urdf"
    path.write_text(text)
    with pytest.raises(ET.ParseError, match="unbound prefix"):  # what the strict parser said before
        ET.parse(path)
    return path


def test_the_extensions_are_left_out_and_the_urdf_kept(drake_urdf):
    root = read_urdf(drake_urdf).getroot()
    assert not [e for e in root.iter() if e.tag.startswith("{")]
    assert all(not k.startswith("{") for e in root.iter() for k in e.attrib)
    plain = ET.parse(bundled_urdf("two_link_paper")).getroot()
    assert [(e.tag, e.attrib) for e in root.iter()] == [(e.tag, e.attrib) for e in plain.iter()]


def test_pinocchio_the_mesh_survey_and_mujoco_all_read_it(drake_urdf):
    robot = ca.load_robot(drake_urdf)
    assert robot.nv == 2
    survey = survey_meshes(drake_urdf, ())
    assert tuple(survey.found) == () and tuple(survey.missing_visual) == ()  # the arm has no meshes
    pytest.importorskip("mujoco")
    engine = ca.MuJoCoPlant().engine(robot, damping=1e3, dt=1e-3)  # B(q) and g(q) checked at load
    q = np.array([0.3, -0.4])
    np.testing.assert_allclose(engine.holding_torque(q), robot.nonlinear_effects(q, np.zeros(2)), atol=1e-9)


def test_malformed_xml_is_still_refused(tmp_path):
    bad = tmp_path / "bad.urdf"
    bad.write_text('<robot name="x"><link name="a"></robot>')
    with pytest.raises(ET.ParseError, match="mismatched tag"):
        read_urdf(bad)
