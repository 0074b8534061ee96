"""Every registered step equals its reference on the same interval, and every reference always applies."""

from __future__ import annotations

import numpy as np
import pytest

from cyclic_arm import native
from cyclic_arm.constraint import project
from cyclic_arm.errors import CyclicArmError
from cyclic_arm.inner import HighGainLoop
from cyclic_arm.sim.steps import STEPS, FreeProblem, Grid, HybridProblem, make_step

WALL_POINT = [-0.106, 1.231]  # rad, projected onto the wall x = 0.6 m
NS = 400  # steps of the interval [1e-3 s]


def _problems(two_link, wall):
    dt = 1e-3
    free = FreeProblem(two_link.simulation_model(dt * np.full(2, 1e3)), HighGainLoop(1e-3, 2), dt)
    q0 = project(wall, np.array(WALL_POINT))
    side = float(np.sign(wall.jacobian(q0)[0, 1]))
    hybrid = HybridProblem(two_link, wall, wall, np.array([0]), eps=1e-3, dt=dt, alpha=250.0, chart_limit=1e2,
                           side=side, projection_tol=1e-12)
    return {"free": (free, np.array([0.4, -0.3]), None), "hybrid": (hybrid, q0, 5.0)}


def _grid(kind: str, rng: np.random.Generator) -> Grid:
    t = 1e-3 * np.arange(1, NS + 1)
    if kind == "free":  # b = η/ε [N m] for η up to 0.5 rad/s: the arm moves by tenths of a radian
        eta = np.column_stack([0.5 * np.sin(2 * np.pi * t), 0.3 * np.cos(3 * t)]) + 0.05 * rng.standard_normal(2)
        u = 1e3 * eta
        return Grid(0.0, 0, u)
    u = np.zeros((NS, 2))
    u[:, 0] = 1e3 * 0.2 * np.sin(np.pi * t)  # (1/ε) u_ζ: ζ̇ up to 0.2 rad/s
    return Grid(0.0, 0, u, np.full((NS, 1), 1e3 * (5.0 + 2.0 * t[0])), record=True)


def _start(step, q0, chi0):
    if chi0 is None:
        step.x[:] = np.concatenate([q0, np.zeros(q0.size)])
    else:
        step.x[step.slices["q"]] = q0
        step.x[step.slices["chi"]] = chi0


PAIRS = [(kind, cls.name, cls.reference) for kind, family in STEPS.items() for cls in family if cls.reference]


def test_every_family_ends_with_a_reference_that_all_others_reach():
    for family in STEPS.values():
        names = [c.name for c in family]
        assert family[-1].reference is None and len(set(names)) == len(names)
        for cls in family:
            ref = cls
            while ref.reference is not None:
                ref = next(c for c in family if c.name == ref.reference)
            assert ref is family[-1]


@pytest.mark.parametrize(("kind", "name", "reference"), PAIRS, ids=[f"{k}-{n}" for k, n, _ in PAIRS])
def test_every_step_equals_its_reference(two_link, wall, rng, kind, name, reference):
    problem, q0, chi0 = _problems(two_link, wall)[kind]
    family = {c.name: c for c in STEPS[kind]}
    assert family[name].refusal(problem) is None and family[reference].refusal(problem) is None
    if name == "native":
        try:
            native.kernel("steps")
        except CyclicArmError as err:
            pytest.skip(f"the native step loops cannot be built here: {str(err).splitlines()[0]}")
    grid = _grid(kind, rng)
    out = {}
    for n in (name, reference):
        step = make_step(n, problem)
        assert step.name == n
        _start(step, q0, chi0)
        uc = None if grid.uc is None else grid.uc.copy()
        g = Grid(grid.t0, grid.step0, grid.u.copy(), uc, grid.d, grid.record)
        rows = step.run(g)
        out[n] = (rows[:, step.slices["q"]].copy(), rows[:, step.slices["v"]].copy(), step.x.copy(), step)
    (qa, va, xa, sa), (qb, vb, xb, sb) = out[name], out[reference]
    assert qa.shape == (NS, 2) and np.ptp(qa, axis=0).max() > 1e-2  # the arm moved: not a vacuous comparison
    np.testing.assert_allclose(qa, qb, rtol=0, atol=1e-10)
    np.testing.assert_allclose(va, vb, rtol=0, atol=1e-8)
    np.testing.assert_allclose(xa[sa.slices["q"]], xb[sb.slices["q"]], rtol=0, atol=1e-10)
    if kind == "hybrid":
        np.testing.assert_allclose(xa[sa.slices["chi"]], xb[sb.slices["chi"]], rtol=0, atol=1e-6)
    else:
        np.testing.assert_allclose(sa.acceleration, sb.acceleration, rtol=0, atol=1e-6)
