"""Locked mimic joints held where their tags put them: chains in any file order, and on every engine.

The arm: base -j0-> l0 -j1-> l1 -j2-> l2 -j3-> l3, j1 mimics j0 (q1 = 2 q0 + 0.1), j2 mimics
j1 (q2 = -q1 + 0.3), and j2's tag comes first in the file. Locking j0, j1, j2 holds them at
q0 = 0, q1 = 0.1, q2 = 0.2 (solved by hand from the tags): the reduced model's kinematics
must equal the full model's there, and an engine's model (MuJoCo, Drake) must equal ours.
"""

from __future__ import annotations

import warnings

import numpy as np
import pinocchio as pin
import pytest

import cyclic_arm as ca
from cyclic_arm.errors import RobotModelError

#: (joint, driver, multiplier, offset) of each mimic tag, in file order: the chain's last link first
TAGS = [("j2", "j1", -1.0, 0.3), ("j1", "j0", 2.0, 0.1)]
HELD = {"j0": 0.0, "j1": 0.1, "j2": 0.2}  # 2*0 + 0.1 = 0.1; -0.1 + 0.3 = 0.2


def _link(name: str) -> str:
    return (
        f'<link name="{name}"><inertial><origin xyz="0 0.15 0.05"/><mass value="1.2"/>'
        '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.012" iyz="0" izz="0.014"/></inertial></link>'
    )


def _joint(name: str, parent: str, child: str, mimic: tuple | None = None) -> str:
    tag = "" if mimic is None else f'<mimic joint="{mimic[1]}" multiplier="{mimic[2]}" offset="{mimic[3]}"/>'
    return (
        f'<joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/>'
        f'<origin xyz="0 0.3 0" rpy="0 0 0.2"/><axis xyz="1 0 0"/>'
        f'<limit lower="-3" upper="3" effort="50" velocity="5"/>{tag}</joint>'
    )


def _urdf(tmp_path, tags=TAGS):
    mimic = {t[0]: t for t in tags}
    joints = {
        "j0": _joint("j0", "base", "l0"),
        "j1": _joint("j1", "l0", "l1", mimic.get("j1")),
        "j2": _joint("j2", "l1", "l2", mimic.get("j2")),
        "j3": _joint("j3", "l2", "l3"),
    }
    order = [t[0] for t in tags] + [j for j in joints if j not in mimic]  # the mimics' tags first, as listed
    body = "".join(_link(n) for n in ("l0", "l1", "l2", "l3")) + "".join(joints[j] for j in order)
    path = tmp_path / "chain.urdf"
    path.write_text(f'<robot name="mimic_chain"><link name="base"/>{body}</robot>')
    return path


@pytest.fixture
def arm(tmp_path):
    return ca.load_robot(_urdf(tmp_path), locked_joints=["j0", "j1", "j2"])


def test_a_chain_of_mimics_listed_out_of_order_is_held_where_its_tags_say(arm, tmp_path):
    full = pin.buildModelFromUrdf(str(_urdf(tmp_path)))
    assert arm.locked_values() == pytest.approx(HELD)
    data_full, data_arm = full.createData(), arm.model.createData()
    for q3 in (-0.8, 0.0, 1.1):
        q_full = np.array([HELD["j0"], HELD["j1"], HELD["j2"], q3])
        pin.framesForwardKinematics(full, data_full, q_full)
        pin.framesForwardKinematics(arm.model, data_arm, np.array([q3]))
        for frame in ("l2", "l3"):
            expected = data_full.oMf[full.getFrameId(frame)]
            got = data_arm.oMf[arm.model.getFrameId(frame)]
            np.testing.assert_allclose(got.homogeneous, expected.homogeneous, atol=1e-12)


@pytest.mark.hostile_api
def test_a_loop_of_mimics_is_refused(tmp_path):
    loop = [("j1", "j2", 1.0, 0.0), ("j2", "j1", 1.0, 0.0)]
    with pytest.raises(RobotModelError, match="loop") as info:
        ca.load_robot(_urdf(tmp_path, loop), locked_joints=["j1", "j2"])
    assert "'j1'" in str(info.value) and "'j2'" in str(info.value)


def test_mujoco_holds_a_locked_mimic_at_its_offset(arm):
    pytest.importorskip("mujoco")
    from cyclic_arm.sim.plants.mujoco import MuJoCoEngine

    engine = MuJoCoEngine(arm, damping=100.0, dt=1e-3)  # its load check compares B(q), g(q) with ours
    assert engine.check_model(samples=5, seed=3) <= 1e-6


def test_drake_holds_a_locked_mimic_at_its_offset(arm):
    pytest.importorskip("pydrake")
    from cyclic_arm.sim.plants.drake import DrakeEngine

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        engine = DrakeEngine(arm, damping=100.0, dt=1e-3)
    assert engine.check_model(samples=5, seed=3) <= 1e-6
