"""``eps = "auto"`` is never predicted slower than the default ε = 1e-3, and its tick floor guards effort limits only.

Two mechanisms seen on external arms, rebuilt here from arms the tests have:

* a light arm, whose ρ(ε) grows slowly with ε: the 25 % slack then reaches an ε above 1e-3 that
  is predicted (and measured) to need more cycles than 1e-3 (UR3e, law (5): 20 cycles against 19);
* a heavy arm with no effort limit on a tick plant: its predicted limit lies below dt, so
  raising ε to dt (the floor, which guards the effort limits) left no ε, although small ε
  converge there (the 5-link pendulum on MuJoCo).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from problems import PAPER_POINTS

import cyclic_arm as ca
from cyclic_arm.control.eps_auto import auto_eps
from cyclic_arm.control.epsilon import corrected_maps
from cyclic_arm.control.epsilon_limit import corrected_radius, first_order_plant
from cyclic_arm.errors import ConfigError

DT = 1e-3
DEFAULT = 1e-3  # [controller] eps when none is given
CYCLE = ca.Cycle(points=PAPER_POINTS, durations=[1.0, 1.0, 1.0])


def planar_urdf(mass: float, length: float, *, limits: bool) -> str:
    """Two uniform rods of ``mass`` [kg] and ``length`` [m] in the x-z plane (axes along y: gravity acts).

    ``limits``: revolute joints with an effort limit of 1000 N m; otherwise continuous joints with none.
    """
    rod = mass * length**2 / 12.0
    kind = "revolute" if limits else "continuous"
    limit = '<limit lower="-3" upper="3" effort="1000" velocity="100"/>' if limits else ""

    def link(name: str) -> str:
        return (
            f'<link name="{name}"><inertial><origin xyz="{length / 2} 0 0"/><mass value="{mass}"/>'
            f'<inertia ixx="1e-6" iyy="{rod}" izz="{rod}" ixy="0" ixz="0" iyz="0"/></inertial></link>'
        )

    def joint(name: str, parent: str, child: str, x: float) -> str:
        return (
            f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{x} 0 0"/><axis xyz="0 1 0"/>{limit}</joint>'
        )

    return (
        f'<robot name="planar2"><link name="base"/>{link("l1")}{link("l2")}'
        f"{joint('j1', 'base', 'l1', 0.0)}{joint('j2', 'l1', 'l2', length)}</robot>"
    )


@pytest.fixture(scope="module")
def arms(tmp_path_factory) -> dict[str, Path]:
    """URDFs: a light arm (0.5 kg, 0.5 m rods: λ_max(B) ≈ 0.37 kg m²), a heavy one (20 kg, 1 m rods: ≈ 59 kg m²).

    The heavy one with continuous joints (no effort limit) and with revolute ones (1000 N m).
    """
    root = tmp_path_factory.mktemp("planar")
    out = {}
    for name, (mass, length, limits) in {"light": (0.5, 0.5, True), "heavy_free": (20.0, 1.0, False),
                                         "heavy_limited": (20.0, 1.0, True)}.items():  # fmt: skip
        out[name] = root / f"{name}.urdf"
        out[name].write_text(planar_urdf(mass, length, limits=limits))
    return out


def controller(robot, law: str, eps: float) -> ca.CyclicController:
    opts = corrected_maps(robot, CYCLE, eps, accel_lag=DT / 2) if law == "eps-corrected" else {}
    return ca.CyclicController(CYCLE, law=law, law_options=opts)


def predicted_cycles(robot, law: str, eps: float) -> float:
    """ln 10⁻⁴ / ln ρ(ε), with ρ of the law built at ``eps`` (its maps, for eps-corrected) on the first-order plant."""
    ctrl = controller(robot, law, eps)
    rho = corrected_radius(ctrl.law, first_order_plant(ctrl, robot, dt=DT), eps)
    return float(np.log(1e-4) / np.log(rho)) if rho < 1 else float("inf")


def chosen(robot, law: str, *, floor: float = 0.0):
    options = {"accel_lag": DT / 2} if law == "eps-corrected" else None
    return auto_eps(controller(robot, law, DEFAULT), robot, DT, corrected_options=options, floor=floor)


@pytest.mark.parametrize(("arm", "law"), [("two_link", "eps-corrected"), ("light", "paper"),
                                          ("light", "internal-state")])  # fmt: skip
def test_auto_is_never_predicted_slower_than_the_default(request, arms, arm, law):
    """Where 1e-3 converges (ρ < 1), the predicted cycles at ε_auto are at most those at 1e-3.

    In each case the 25 % slack alone reaches an ε above 1e-3 that is predicted slower
    (eps-corrected 1.7e-3 on the two-link arm; 2.6e-3 and 2.1e-3 on the light arm).
    """
    robot = ca.load_robot(str(arms[arm])) if arm in arms else request.getfixturevalue(arm)
    at_default = predicted_cycles(robot, law, DEFAULT)
    assert at_default < np.inf
    auto = chosen(robot, law)
    assert predicted_cycles(robot, law, auto.eps) <= at_default * (1 + 1e-9)
    assert auto.eps >= DEFAULT  # the slack's choice was above the default: kept at the default, not below it


def test_auto_is_no_slower_than_1e3_measured_on_a_light_arm(arms):
    """Measured: cycles until the position error stays below 1e-6 rad, 30 disturbed cycles (law (5))."""
    robot = ca.load_robot(str(arms["light"]))

    def cycles_to(eps: float) -> int:
        dist = ca.PeriodicTorque.build(2, amplitude=[0.3, 0.3])
        res = ca.simulate(
            robot,
            controller(robot, "paper", eps),
            ca.RunOptions(cycles=30, eps=eps, dt=DT, initial_offset=[0.02, -0.02]),
            disturbance=dist,
        )
        err = res.errors["position"].max(axis=1)
        above = np.flatnonzero(err >= 1e-6)
        assert not res.diverged and above.size < err.size, f"{eps:g} did not reach 1e-6 rad"
        return int(above[-1] + 2) if above.size else 1

    assert cycles_to(chosen(robot, "paper").eps) <= cycles_to(DEFAULT)


def _scenario(urdf: Path, plant: str, *, cycles: int = 2) -> str:
    return (
        f'[robot]\nurdf = "{urdf}"\n[cycle]\npoints = {PAPER_POINTS!r}\ndurations = [1.0, 1.0, 1.0]\n'
        f'[controller]\neps = "auto"\nlaw = "internal-state"\n'
        f"[simulation]\ncycles = {cycles}\ndt = {DT}\ninitial_offset = [0.02, -0.02]\n"
        f'[plant]\nengine = "{plant}"\n'
    )


def test_the_tick_floor_is_waived_for_an_arm_without_effort_limits(arms):
    """No ε ≥ dt is predicted to converge on the heavy arm, and it has no effort limit the floor would guard:
    on MuJoCo "auto" takes the rate's choice below dt, and the run converges (measured: 1e-6 rad within 5 cycles)."""
    from cyclic_arm.scenario import parse_scenario, run_scenario

    robot = ca.load_robot(str(arms["heavy_free"]))
    assert not np.any(np.isfinite(robot.effort_limit) & (robot.effort_limit > 0))
    ours = chosen(robot, "internal-state")
    assert ours.limit < DT  # the case: the floor dt lies beyond the predicted limit
    ticked = chosen(robot, "internal-state", floor=DT)
    assert ticked.eps == ours.eps < DT and ticked.floor_waived and "no joint has an effort limit" in ticked.reason()

    res = run_scenario(parse_scenario(_scenario(arms["heavy_free"], "mujoco", cycles=5)))
    assert res.meta["eps_auto"]["eps"] < DT and not res.diverged
    assert res.max_errors()[-1, 0] < 1e-6


def test_the_tick_floor_still_refuses_an_arm_with_effort_limits(arms):
    """The same heavy arm with effort limits: below dt the tick's torque trips them, above it the cycle is
    predicted to diverge, so "auto" is refused naming the field."""
    robot = ca.load_robot(str(arms["heavy_limited"]))
    assert chosen(robot, "internal-state").limit < DT
    with pytest.raises(ConfigError, match="at or above dt") as info:
        chosen(robot, "internal-state", floor=DT)
    assert info.value.field == "controller.eps"
