"""A validated scenario -> the robot, the controller, the run's options and the plant, and the run.

One :func:`build` serves the free and the constrained arm: load the robot, check the points
against it, resolve ε, build the disturbance and the :class:`~cyclic_arm.sim.RunOptions`
(the ``[simulation]`` table key by key), the controller (Section 2's, or the surfaces and the
hybrid controller of Section 3) and the plant the ``[plant]`` table names, from the registry
:data:`~cyclic_arm.sim.plants.PLANTS`. :func:`run_scenario` hands them to the one
:func:`~cyclic_arm.sim.simulate`.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..constraint import (
    CoulombFriction,
    FrameConstraint,
    SumOfReactions,
    TangentialReaction,
    ViscousFriction,
    make_constraint,
)
from ..control.cyclic import CyclicController
from ..control.eps_auto import auto_eps
from ..control.epsilon import corrected_maps
from ..control.hybrid import HybridCycleController
from ..disturbance import PeriodicTorque
from ..errors import ConfigError
from ..inner import EncoderMeasurement, HighGainLoop, InnerLoop
from ..inner.force_laws import check_force_law
from ..results import Results
from ..robot import Robot, load_robot
from ..sensors import Encoder
from ..sim import PLANTS, Plant, RunOptions, simulate
from ..sim.plants import PinocchioPlant, PlaneContact, TickPlant
from .fields import number, string
from .spec import RobotSpec, Scenario

__all__ = ["Built", "build", "load_scenario_robot", "make_surface", "resolve_eps",
           "run_scenario"]

def resolve_eps(sc: Scenario, robot: Robot) -> tuple[Scenario, dict[str, Any] | None]:
    """``sc`` with ``eps = "auto"`` replaced by the ε of :func:`~cyclic_arm.control.eps_auto.auto_eps`.

    That is the largest ε predicted to need at most 25 % more cycles than the fastest ε, for
    any law (the criterion is stated in :mod:`cyclic_arm.control.eps_auto`). Returns the
    scenario (unchanged when ε is a number) and, for "auto", the record of
    :meth:`~cyclic_arm.control.eps_auto.AutoEps.record` with its ``reason`` line
    (:func:`run_scenario` puts it in the results' meta as ``eps_auto``, hence in
    summary.json). The studies and sweeps call it on their own, before any :func:`build`,
    to resolve "auto" once per controller instead of once per simulation.

    Raises:
        ConfigError: "auto" with a ``[constraint]`` table, with points that do not fit the
            robot, or when no ε is predicted to converge.
    """
    if sc.controller.eps != "auto":
        return sc, None
    fld = "controller.eps"
    if sc.constraint is not None:
        raise ConfigError('"auto" is derived for the free arm only, not with a [constraint] table', field=fld)
    # called without build (studies, sweeps), points of the wrong size would reach the predictor's
    # matrices and fail there with no field; build has checked them already, and the check is cheap
    sc.cycle.check_limits(robot.lower, robot.upper)
    opts = dict(sc.controller.options)
    corrected = None
    if sc.controller.law == "eps-corrected":
        corrected = {"accel_lag": sc.simulation.dt / 2, **_corrected_options(opts)}
        # a stand-in for the law's maps, which the predictor rebuilds at every ε it tries
        opts.update(corrected_maps(robot, sc.cycle, 1e-3, basis=sc.controller.basis, **corrected))
    ctrl = CyclicController(sc.cycle, gain=sc.controller.gain, basis=sc.controller.basis, law=sc.controller.law,
                            law_options=opts)
    ticks = PLANTS[sc.plant].can("ticks")  # the loop applied once per tick: ε ≥ dt (control/eps_auto.py)
    chosen = auto_eps(ctrl, robot, sc.simulation.dt, corrected_options=corrected,
                      floor=sc.simulation.dt if ticks else 0.0)
    out = replace(sc, controller=replace(sc.controller, eps=chosen.eps))
    return out, chosen.record()


def load_scenario_robot(spec: RobotSpec) -> Robot:
    """The robot a ``[robot]`` table names."""
    return load_robot(spec.source, package_dirs=list(spec.package_dirs) or None, locked_joints=spec.locked_joints,
                      gravity=spec.gravity)


@dataclass(frozen=True)
class Built:
    """What a scenario builds: everything :func:`~cyclic_arm.sim.simulate` takes.

    Attributes:
        robot: the arm. controller: the cycle controller (free or hybrid).
        options: the run's options ([simulation], ε of [controller]).
        plant: the plant of ``[plant]``, with its settings.
        disturbance: the ``[disturbance]`` torque, or None. inner: the inner loop of ``[sensors]``, or None.
        scenario: the scenario, with ε resolved.
        eps_auto: for ``eps = "auto"``, the record of how ε was chosen (:func:`resolve_eps`), else None.
    """

    robot: Robot
    controller: CyclicController | HybridCycleController
    options: RunOptions
    plant: Plant
    disturbance: PeriodicTorque | None
    inner: InnerLoop | None
    scenario: Scenario
    eps_auto: dict[str, Any] | None = None


def _options(sc: Scenario, n: int) -> RunOptions:
    """The ``[simulation]`` table, key by key, and ``[controller] eps`` as RunOptions."""
    sim = sc.simulation
    off = sim.initial_offset
    if off is not None and len(off) != n:
        raise ConfigError(f"must have {n} entries, got {len(off)}", field="simulation.initial_offset")
    return sim.replace(eps=sc.controller.eps)


def build(sc: Scenario) -> Built:
    """The robot, controller, options and plant of a scenario, free or constrained (``[constraint]``)."""
    robot = load_scenario_robot(sc.robot)
    n = robot.nv
    if sc.cycle.n != n:
        raise ConfigError(f"each point must have {n} joint values (robot {robot.name!r} has {n} joints), "
                          f"got {sc.cycle.n}", field="cycle.points")
    sc.cycle.check_limits(robot.lower, robot.upper)
    sc, auto = resolve_eps(sc, robot)
    options = _options(sc, n)
    dist = PeriodicTorque.build(n, **sc.disturbance) if sc.disturbance is not None else None
    if sc.constraint is not None:
        ctrl, true, tangential = _hybrid(sc, robot)
        inner = None
    else:
        ctrl, inner = _free(sc, robot)
        true = tangential = None
    return Built(robot, ctrl, options, make_scenario_plant(sc, true, tangential), dist, inner, sc, auto)


def _free(sc: Scenario, robot: Robot) -> tuple[CyclicController, InnerLoop | None]:
    """The free arm's controller and, with ``[sensors]``, its measured inner loop."""
    opts = dict(sc.controller.options)
    if sc.controller.law == "eps-corrected" and not {"L", "P"} <= set(opts):
        # a model-based law: its corrected maps come from the robot, which only the scenario knows
        extra = _corrected_options(opts)
        opts.update(corrected_maps(robot, sc.cycle, sc.controller.eps, basis=sc.controller.basis, **extra))
    ctrl = CyclicController(sc.cycle, gain=sc.controller.gain, basis=sc.controller.basis, law=sc.controller.law,
                            law_options=opts)
    inner = None
    if sc.sensors is not None:
        # with sensor faults, z is estimated from an encoder read at every step
        enc_keys = ("resolution", "noise_std", "dropout", "seed")
        encoder = Encoder(**{k: v for k, v in sc.sensors.items() if k in enc_keys})
        fit = {k: v for k, v in sc.sensors.items() if k in ("window", "degree")}
        inner = EncoderMeasurement(HighGainLoop(sc.controller.eps, robot.nv), encoder, dt=sc.simulation.dt, **fit)
    return ctrl, inner


def _corrected_options(opts: dict[str, Any]) -> dict[str, Any]:
    """The ``eps-corrected`` maps' options (``scale``, ``accel_lag``, ``form``), checked and taken out of ``opts``."""
    extra: dict[str, Any] = {k: number(opts.pop(k), f"controller.options.{k}") for k in ("scale", "accel_lag")
                             if k in opts}
    if "form" in opts:
        extra["form"] = string(opts.pop("form"), "controller.options.form")
    return extra


def make_surface(robot: Robot, kind: str, frame: str, geo: dict[str, Any]) -> FrameConstraint:
    """The surface of a ``[constraint]`` (or its ``model``) on ``robot``."""
    kwargs = {k: (np.array(v) if isinstance(v, tuple) else v) for k, v in geo.items()}
    return make_constraint(robot, kind, frame, **kwargs)


def _hybrid(sc: Scenario, robot: Robot) -> tuple[HybridCycleController, FrameConstraint, TangentialReaction | None]:
    """The hybrid controller on the model surface, the true surface and its friction (``[constraint]``)."""
    spec = sc.constraint
    true = make_surface(robot, spec.kind, spec.frame, spec.geometry)
    model = true if spec.model_kind is None else make_surface(robot, spec.model_kind, spec.frame, spec.model_geometry)
    forces = np.array(sc.forces, dtype=float)
    if forces.shape[1] != true.m:
        raise ConfigError(f"a {spec.kind} has m = {true.m} normal force components per point, got "
                          f"{forces.shape[1]}", field="cycle.forces")
    if model.m != true.m:
        raise ConfigError(f"the model surface must have m = {true.m} rows like the true one, got {model.m}",
                          field="constraint.model.kind")
    ctrl = HybridCycleController(model, sc.cycle.points, forces, sc.cycle.durations, gain=sc.controller.gain,
                                 basis=sc.controller.basis, law=sc.controller.law,
                                 law_options=sc.controller.options, independent=spec.independent,
                                 tangential_feedforward=sc.controller.tangential_feedforward)
    parts = [ViscousFriction(true, spec.friction)] if spec.friction > 0 else []
    parts += [CoulombFriction(true, spec.coulomb)] if spec.coulomb > 0 else []
    tangential = None if not parts else parts[0] if len(parts) == 1 else SumOfReactions(parts)
    return ctrl, true, tangential


@contextmanager
def step_field() -> Iterator[None]:
    """Re-raise a ``ConfigError`` on the simulator's ``step`` argument as ``simulation.step``."""
    try:
        yield
    except ConfigError as err:
        if err.field != "step":
            raise
        raise ConfigError(err.message, field="simulation.step") from err


#: The ``[plant]`` keys that choose the servo's tick form of law (10), not the contact.
FORCE_KEYS = ("force_law", "force_gain")


def contact_of(sc: Scenario) -> PlaneContact:
    """The :class:`~cyclic_arm.sim.plants.PlaneContact` of a ``[constraint]`` plane on an engine's contact."""
    geo = sc.constraint.geometry
    settings = {k: v for k, v in (sc.contact or {}).items() if k not in FORCE_KEYS}
    radius = settings.pop("contact_radius", 0.01)
    return PlaneContact(sc.constraint.frame, tuple(geo["normal"]), float(geo.get("offset", 0.0)), radius=radius,
                        **settings)


def force_law_of(sc: Scenario) -> dict[str, Any]:
    """``force_law`` and ``force_gain`` of the servo on a real contact, checked (default the compliant law, k = 0)."""
    settings = sc.contact or {}
    name, k = check_force_law(settings.get("force_law", "compliant"), settings.get("force_gain", 0.0))
    return {"force_law": name, "force_gain": k}


def make_scenario_plant(sc: Scenario, true: FrameConstraint | None, tangential: TangentialReaction | None) -> Plant:
    """The plant ``[plant] engine`` names, with the scenario's settings.

    Our plant takes the true surface (a rigid one) and its friction; a plant whose engine a
    servo drives takes the contact of a ``[constraint]`` plane and the servo's force law.
    """
    cls = PLANTS[sc.plant]
    if issubclass(cls, PinocchioPlant):
        return cls(constraint=true, tangential=tangential, payload=sc.payload)
    if issubclass(cls, TickPlant):
        contact = contact_of(sc) if sc.constraint is not None else None
        return cls(contact=contact, payload=sc.payload, **force_law_of(sc))
    return cls()


def run_scenario(sc: Scenario, *, cycles: int | None = None, progress: Callable[[int, int], None] | None = None,
                 record: bool | None = None) -> Results:
    """Build and simulate a scenario on its plant; ``cycles``/``record`` override the file.

    A scenario with a ``[constraint]`` table runs the hybrid scheme of Section 3; every plant
    goes through the one :func:`~cyclic_arm.sim.simulate`.
    """
    b = build(sc)
    changes: dict[str, Any] = {"progress": progress}
    if cycles is not None:
        changes["cycles"] = cycles
    if record is not None:
        changes["record"] = record
    options = b.options.replace(**changes)
    with step_field():
        res = simulate(b.robot, b.controller, options, plant=b.plant, disturbance=b.disturbance, inner=b.inner)
    res.meta["scenario"] = sc.name
    if b.eps_auto is not None:  # the ε the run used, and why it was chosen
        res.meta["eps_auto"] = b.eps_auto
    res.meta["slow_radius"] = b.controller.slow_radius()
    if sc.constraint is not None:
        res.meta["friction"] = sc.constraint.friction
        res.meta["coulomb"] = sc.constraint.coulomb
    if sc.task is not None:
        res.meta["task_space"] = sc.task.summary()
    return res
