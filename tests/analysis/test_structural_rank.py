"""Singularities along the cycle against the rank a frame's task has by construction.

A chain of revolute joints about parallel axes moves its tip in a plane, and a frame on a
cart-pole's pivot moves along the rail only: their Jacobians lose rank everywhere, which is
no singularity of the cycle. The expected singular values come from the closed-form
Jacobians of these chains, written here by hand.
"""

from __future__ import annotations

import numpy as np
import pytest

import cyclic_arm as ca
from cyclic_arm import Cycle, CyclicController
from cyclic_arm.analysis.plan import slow_plan
from cyclic_arm.analysis.singularity import NEAR_SINGULAR, manipulability
from cyclic_arm.cli.app import main

LINK = '<link name="{n}"><inertial><origin xyz="{c}"/><mass value="{m}"/><inertia ixx="{i}" iyy="{i}" izz="{i}" ixy="0" ixz="0" iyz="0"/></inertial></link>'  # noqa: E501
L = 0.2  # m: each link of the planar chain
POLE = 0.5  # m: the cart-pole's pivot to its tip


def _planar_chain(n: int) -> str:
    """``n`` links of length L about parallel z axes, and a tip frame at the end of the last."""
    parts = ['<robot name="planar5">', '<link name="base"/>']
    for i in range(1, n + 1):
        parent, origin = ("base", "0 0 0") if i == 1 else (f"l{i - 1}", f"{L} 0 0")
        parts += [LINK.format(n=f"l{i}", c=f"{L / 2} 0 0", m=1.0, i=0.01),
                  f'<joint name="j{i}" type="revolute"><parent link="{parent}"/><child link="l{i}"/>'
                  f'<origin xyz="{origin}"/><axis xyz="0 0 1"/>'
                  '<limit lower="-3" upper="3" effort="50" velocity="5"/></joint>']
    parts.append(f'<link name="tip"/><joint name="tipj" type="fixed"><parent link="l{n}"/><child link="tip"/>'
                 f'<origin xyz="{L} 0 0"/></joint></robot>')
    return "\n".join(parts)


#: pybullet's cart-pole: a cart on a rail along x, a pole on a continuous joint about y; the last
#: frame, "pole", sits on the pivot. A "tip" frame is added POLE up the pole when asked.
CART_POLE = """<robot name="cartpole">
<link name="slideBar"/>
<link name="cart"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
<link name="pole"><inertial><origin xyz="0 0 0.5"/><mass value="0.1"/><inertia ixx="0.01" iyy="0.01" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial></link>
<joint name="slider_to_cart" type="prismatic"><parent link="slideBar"/><child link="cart"/><axis xyz="1 0 0"/><limit lower="-15" upper="15" effort="1000" velocity="5"/></joint>
<joint name="cart_to_pole" type="continuous"><parent link="cart"/><child link="pole"/><axis xyz="0 1 0"/></joint>
{tip}</robot>"""  # noqa: E501
POLE_TIP = (f'<link name="tip"/><joint name="tipj" type="fixed"><parent link="pole"/><child link="tip"/>'
            f'<origin xyz="0 0 {POLE}"/></joint>')

BENT = [[0.3, 0.4, 0.5, 0.4, 0.3], [0.5, 0.6, 0.4, 0.2, 0.1], [0.2, 0.3, 0.6, 0.5, 0.4]]  # rad
STRAIGHT = [[0.3, 0.4, 0.5, 0.4, 0.3], [0.5, 0.6, 0.4, 0.2, 0.1], [0.0, 0.0, 0.0, 0.0, 0.0]]  # rad, last: stretched


def _planar_sv(q: np.ndarray) -> np.ndarray:
    """Singular values of the tip's planar (x, y) Jacobian: column i is ẑ × (p_tip − p_i)."""
    angles = np.cumsum(q)
    ends = np.cumsum(L * np.stack([np.cos(angles), np.sin(angles)], axis=1), axis=0)
    joints = np.vstack([[0.0, 0.0], ends[:-1]])
    r = ends[-1] - joints
    return np.linalg.svd(np.stack([-r[:, 1], r[:, 0]]), compute_uv=False)


def _scenario(tmp_path, urdf: str, points) -> str:
    (tmp_path / "arm.urdf").write_text(urdf)
    path = tmp_path / "s.toml"
    path.write_text(f'[robot]\nurdf = "arm.urdf"\n[cycle]\npoints = {points}\ndurations = [1.0, 1.0, 1.0]\n'
                    "[controller]\neps = 1e-3\n")
    return str(path)


@pytest.fixture()
def planar5(tmp_path):
    (tmp_path / "planar5.urdf").write_text(_planar_chain(5))
    return ca.load_robot(tmp_path / "planar5.urdf")


def test_a_planar_chain_has_rank_2_and_the_planar_inverse_condition(planar5):
    plan = slow_plan(CyclicController(Cycle(BENT, [1.0, 1.0, 1.0])), planar5, samples=20)
    man = manipulability(plan, planar5, "tip")
    assert man.rows == 3 and man.rank == 2
    for q, inv, w in zip(plan.q, man.inverse_condition, man.w, strict=True):
        sv = _planar_sv(q)
        assert abs(inv - sv[1] / sv[0]) < 1e-10
        assert abs(w - sv[0] * sv[1]) < 1e-10
    assert not man.near_singular


def test_a_planar_chain_through_its_stretched_pose_is_singular(planar5):
    # stretched, every column is along y: rank 1 below the chain's 2
    plan = slow_plan(CyclicController(Cycle(STRAIGHT, [1.0, 1.0, 1.0])), planar5, samples=20)
    man = manipulability(plan, planar5, "tip")
    assert man.rank == 2 and man.near_singular
    np.testing.assert_allclose(plan.q[man.worst], 0.0, atol=1e-12)
    assert man.inverse_condition[man.worst] < 1e-12


def test_check_does_not_warn_about_a_planar_chain_bent_throughout(tmp_path, capsys):
    assert main(["check", _scenario(tmp_path, _planar_chain(5), BENT)]) == 0
    out, err = capsys.readouterr()
    assert "singularity" not in err, err
    line = next(ln for ln in out.splitlines() if ln.startswith("manipulability of 'tip'"))
    assert "rank 2" in line  # says that the frame moves in a plane by construction
    worst = min(_planar_sv(np.array(q))[1] / _planar_sv(np.array(q))[0] for q in BENT)
    assert float(line.split("smallest σ_min/σ_max ")[1].split()[0]) <= worst + 1e-4


def test_check_warns_about_a_planar_chain_through_its_stretched_pose(tmp_path, capsys):
    assert main(["check", _scenario(tmp_path, _planar_chain(5), STRAIGHT)]) == 0
    err = capsys.readouterr().err
    assert "warning: the cycle passes near a singularity of 'tip'" in err
    assert "q = [0.0, 0.0, 0.0, 0.0, 0.0] rad" in err


def test_the_cart_pole_pivot_moves_along_the_rail_only(tmp_path, capsys):
    path = _scenario(tmp_path, CART_POLE.format(tip=""), [[0.0, 0.3], [0.5, -0.3], [0.2, 0.0]])
    robot = ca.load_robot(tmp_path / "arm.urdf")
    plan = slow_plan(CyclicController(Cycle([[0.0, 0.3], [0.5, -0.3], [0.2, 0.0]], [1.0] * 3)), robot, samples=20)
    man = manipulability(plan, robot, "pole")
    # the pivot's Jacobian is [[1, 0], [0, 0], [0, 0]] everywhere: one singular value, 1
    assert man.rank == 1
    np.testing.assert_allclose(man.w, 1.0, rtol=1e-12)
    np.testing.assert_allclose(man.inverse_condition, 1.0, rtol=1e-12)
    assert main(["check", path]) == 0
    assert "singularity" not in capsys.readouterr().err


def test_the_cart_pole_tip_is_singular_with_the_pole_upright(tmp_path):
    (tmp_path / "arm.urdf").write_text(CART_POLE.format(tip=POLE_TIP))
    robot = ca.load_robot(tmp_path / "arm.urdf")
    points = [[0.0, 0.3], [0.5, -0.3], [0.2, 0.0]]  # the last: the pole upright, its tip moving along x only
    plan = slow_plan(CyclicController(Cycle(points, [1.0] * 3)), robot, samples=20)
    man = manipulability(plan, robot, "tip")
    assert man.rank == 2 and man.near_singular
    for q, inv in zip(plan.q, man.inverse_condition, strict=True):
        th = q[1]  # tip at (x + POLE sin θ, 0, POLE cos θ): columns (1, 0, 0), (POLE cos θ, 0, −POLE sin θ)
        sv = np.linalg.svd([[1.0, POLE * np.cos(th)], [0.0, -POLE * np.sin(th)]], compute_uv=False)
        assert abs(inv - sv[1] / sv[0]) < 1e-10
    assert man.inverse_condition[man.worst] < NEAR_SINGULAR


def test_a_frame_that_does_not_move_has_rank_0_and_no_warning(planar5):
    plan = slow_plan(CyclicController(Cycle(BENT, [1.0, 1.0, 1.0])), planar5, samples=5)
    man = manipulability(plan, planar5, "base")
    assert man.rank == 0 and not man.near_singular
