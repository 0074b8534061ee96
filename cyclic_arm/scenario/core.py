"""Scenario files: TOML -> validated frozen settings -> robot, controller and run.

A scenario has the tables ``[robot]``, ``[cycle]``, ``[controller]``, optional
``[disturbance]``, ``[simulation]``, ``[sensors]`` (sensor faults: an encoder with
quantisation, noise and dropped samples) and ``[constraint]`` (a constrained arm,
Section 3: see :mod:`cyclic_arm.hybrid_scenario`; then ``[cycle] forces`` is required).
Every value is checked here, and every problem raises
:class:`~cyclic_arm.errors.ConfigError` naming the field (``table.key``).
Unknown keys are refused, so a typo never passes silently. Nothing is ``eval``-ed.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from ..control.cyclic import CyclicController
from ..cycle import Cycle
from ..disturbance import PeriodicTorque
from ..errors import ConfigError
from ..results import Results
from ..robot import Robot, load_robot
from ..sim.free import simulate
from ..sim.steps import step_names

__all__ = [
    "DEFAULT_SCENARIO",
    "Scenario",
    "build",
    "load_scenario",
    "parse_scenario",
    "run_scenario",
    "scenario_warnings",
]

#: Name of the embedded default scenario (the paper's two-link arm on its cycle).
DEFAULT_SCENARIO = "two_link_paper"

_TABLES = {
    "robot": {"name", "urdf", "package_dirs", "locked_joints", "gravity"},
    "cycle": {"points", "durations", "forces"},
    "controller": {"eps", "gain", "basis", "law", "options"},
    "disturbance": {"amplitude", "offset", "phase", "period"},
    "simulation": {"cycles", "dt", "initial_offset", "record", "record_every", "divergence_bound", "step"},
    "sensors": {"resolution", "noise_std", "dropout", "seed", "window", "degree"},
    "constraint": {"kind", "frame", "normal", "center", "radius", "direction", "offset", "friction", "model",
                   "independent"},
}


@dataclass(frozen=True)
class RobotSpec:
    """``[robot]``: a bundled/example-robot-data ``name`` or a ``urdf`` path."""

    source: str
    package_dirs: tuple[str, ...] = ()
    locked_joints: tuple[str, ...] = ()
    gravity: bool = True


@dataclass(frozen=True)
class ControllerSpec:
    """``[controller]``: ε, gain E_k = gain·I, basis, law name and law options."""

    eps: float = 1e-3
    gain: float = 0.5
    basis: str = "poly3"
    law: str = "paper"
    options: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class SimulationSpec:
    """``[simulation]``: cycles, dt [s], initial offset [rad], recording, divergence bound [rad], step loop.

    ``step`` is ``simulate``'s (:data:`cyclic_arm.integrator_native.STEPS`) or, with a
    ``[constraint]`` table, ``simulate_hybrid``'s (:data:`cyclic_arm.hybrid_steps.STEPS`).
    """

    cycles: int = 40
    dt: float = 1e-3
    initial_offset: tuple[float, ...] | None = None
    record: bool = False
    record_every: int = 10
    divergence_bound: float = 50.0
    step: str = "auto"


@dataclass(frozen=True)
class Scenario:
    """A validated scenario; ``disturbance`` and ``constraint`` are None when their table is absent.

    ``forces`` holds ``[cycle] forces`` (χ_k^d [N], r tuples of m) for a constrained arm.
    """

    name: str
    robot: RobotSpec
    cycle: Cycle
    controller: ControllerSpec
    simulation: SimulationSpec
    disturbance: dict[str, Any] | None = None
    base_dir: Path = Path(".")
    sensors: dict[str, Any] | None = None
    constraint: Any = None
    forces: tuple[tuple[float, ...], ...] | None = None


# ------------------------------------------------------------------ validators
def _num(val: Any, fld: str, *, positive: bool = False, integer: bool = False) -> float:
    if isinstance(val, bool) or not isinstance(val, (int, float)):
        raise ConfigError(f"must be a number, got {type(val).__name__} {val!r}", field=fld)
    if not math.isfinite(val):
        raise ConfigError(f"must be finite, got {val!r}", field=fld)
    if integer and int(val) != val:
        raise ConfigError(f"must be an integer, got {val!r}", field=fld)
    if positive and val <= 0:
        raise ConfigError(f"must be > 0, got {val!r}", field=fld)
    return int(val) if integer else float(val)


def _vec(val: Any, fld: str) -> tuple[float, ...]:
    if not isinstance(val, list):
        raise ConfigError(f"must be a list of numbers, got {type(val).__name__}", field=fld)
    return tuple(_num(x, f"{fld}[{i}]") for i, x in enumerate(val))


def _str(val: Any, fld: str) -> str:
    if not isinstance(val, str) or not val:
        raise ConfigError(f"must be a non-empty string, got {val!r}", field=fld)
    return val


def _strs(val: Any, fld: str) -> tuple[str, ...]:
    if not isinstance(val, list):
        raise ConfigError(f"must be a list of strings, got {type(val).__name__}", field=fld)
    return tuple(_str(x, f"{fld}[{i}]") for i, x in enumerate(val))


def _table(doc: dict[str, Any], name: str, required: bool) -> dict[str, Any]:
    tab = doc.get(name)
    if tab is None:
        if required:
            raise ConfigError("missing table", field=name)
        return {}
    if not isinstance(tab, dict):
        raise ConfigError(f"must be a table, got {type(tab).__name__}", field=name)
    unknown = sorted(set(tab) - _TABLES[name])
    if unknown:
        raise ConfigError(
            f"unknown key {unknown[0]!r}; valid keys: {', '.join(sorted(_TABLES[name]))}", field=f"{name}.{unknown[0]}"
        )
    return tab


# ------------------------------------------------------------------ parsing
def parse_scenario(
    text: str, *, name: str = "scenario", base_dir: str | Path = ".", ignore_tables: tuple[str, ...] = ()
) -> Scenario:
    """Parse and validate scenario TOML ``text``; relative paths resolve against ``base_dir``.

    ``ignore_tables`` names extra top-level tables that a caller reads itself (e.g. a
    sweep file's ``[sweep]``); they are skipped instead of refused.
    """
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"malformed TOML: {exc}", field="scenario") from exc
    doc = {k: v for k, v in doc.items() if k not in ignore_tables}
    unknown = sorted(set(doc) - set(_TABLES))
    if unknown:
        raise ConfigError(f"unknown table; valid tables: {', '.join(sorted(_TABLES))}", field=unknown[0])

    rob = _table(doc, "robot", True)
    if ("name" in rob) == ("urdf" in rob):
        raise ConfigError("give exactly one of 'name' or 'urdf'", field="robot")
    source = _str(rob["name"], "robot.name") if "name" in rob else _str(rob["urdf"], "robot.urdf")
    base = Path(base_dir)
    if "urdf" in rob and not Path(source).is_absolute():
        source = str((base / source).resolve())
    gravity = rob.get("gravity", True)
    if not isinstance(gravity, bool):
        raise ConfigError(f"must be true or false, got {gravity!r}", field="robot.gravity")
    pkg = tuple(str((base / p).resolve()) for p in _strs(rob.get("package_dirs", []), "robot.package_dirs"))
    robot = RobotSpec(source, pkg, _strs(rob.get("locked_joints", []), "robot.locked_joints"), gravity)

    cyc = _table(doc, "cycle", True)
    for key in ("points", "durations"):
        if key not in cyc:
            raise ConfigError("missing key", field=f"cycle.{key}")
    pts_raw = cyc["points"]
    if not isinstance(pts_raw, list) or not pts_raw:
        raise ConfigError("must be a non-empty list of joint vectors", field="cycle.points")
    pts = [_vec(p, f"cycle.points[{i}]") for i, p in enumerate(pts_raw)]
    if len({len(p) for p in pts}) != 1:
        raise ConfigError(f"all points must have the same length, got {[len(p) for p in pts]}", field="cycle.points")
    durs = _vec(cyc["durations"], "cycle.durations")
    if len(durs) != len(pts):
        raise ConfigError(f"must have one entry per point ({len(pts)}), got {len(durs)}", field="cycle.durations")
    for i, d in enumerate(durs):
        if d <= 0:
            raise ConfigError(f"must be > 0 s, got {d}", field=f"cycle.durations[{i}]")
    cycle = Cycle(np.array(pts), np.array(durs))

    ctl = _table(doc, "controller", False)
    opts = ctl.get("options", {})
    if not isinstance(opts, dict):
        raise ConfigError("must be a table of law options", field="controller.options")
    controller = ControllerSpec(
        eps=_num(ctl.get("eps", 1e-3), "controller.eps", positive=True),
        gain=_num(ctl.get("gain", 0.5), "controller.gain"),
        basis=_str(ctl.get("basis", "poly3"), "controller.basis"),
        law=_str(ctl.get("law", "paper"), "controller.law"),
        options=dict(opts),
    )

    dis = _table(doc, "disturbance", False)
    disturbance = None
    if "disturbance" in doc:
        disturbance = {
            k: (_vec(v, f"disturbance.{k}") if k != "period" else _num(v, "disturbance.period", positive=True))
            for k, v in dis.items()
        }

    sim = _table(doc, "simulation", False)
    off = sim.get("initial_offset")
    record = sim.get("record", False)
    if not isinstance(record, bool):
        raise ConfigError(f"must be true or false, got {record!r}", field="simulation.record")
    simulation = SimulationSpec(
        cycles=_num(sim.get("cycles", 40), "simulation.cycles", positive=True, integer=True),
        dt=_num(sim.get("dt", 1e-3), "simulation.dt", positive=True),
        initial_offset=None if off is None else _vec(off, "simulation.initial_offset"),
        record=record,
        record_every=_num(sim.get("record_every", 10), "simulation.record_every", positive=True, integer=True),
        divergence_bound=_num(sim.get("divergence_bound", 50.0), "simulation.divergence_bound", positive=True),
        step=_str(sim.get("step", "auto"), "simulation.step"),
    )
    sensors = None
    if "sensors" in doc:
        sen = _table(doc, "sensors", False)
        sensors = {k: _num(v, f"sensors.{k}", integer=k in ("seed", "degree")) for k, v in sen.items()}
    constraint, forces = None, None
    if "constraint" in doc:
        from .hybrid import parse_constraint, parse_forces

        constraint = parse_constraint(doc["constraint"])
        if "forces" not in cyc:
            raise ConfigError("missing key (a [constraint] scenario needs the normal forces χ_k^d [N])",
                              field="cycle.forces")
        forces = parse_forces(cyc["forces"], cycle.r)
    elif "forces" in cyc:
        raise ConfigError("forces are only used with a [constraint] table", field="cycle.forces")
    valid = step_names("hybrid" if constraint is not None else "free")
    if simulation.step not in valid:
        raise ConfigError(f"unknown step {simulation.step!r}; valid{' with a [constraint] table' * bool(constraint)}: "
                          f"{', '.join(valid)}", field="simulation.step")
    return Scenario(name, robot, cycle, controller, simulation, disturbance, base, sensors, constraint, forces)


def scenario_warnings(sc: Scenario) -> list[str]:
    """Legal settings that defeat the method, e.g. a disturbance that is not T-periodic."""
    out = []
    period = (sc.disturbance or {}).get("period")
    if period is not None:
        ratio = sc.cycle.period / period
        if abs(ratio - round(ratio)) > 1e-9:
            out.append(
                f"disturbance.period = {period:g} s does not divide the cycle period T = {sc.cycle.period:g} s: "
                "the disturbance is not T-periodic and is not rejected exactly"
            )
    return out


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file (or the embedded default by name)."""
    if str(path) == DEFAULT_SCENARIO:
        text = resources.files("cyclic_arm").joinpath(f"scenarios/{DEFAULT_SCENARIO}.toml").read_text()
        return parse_scenario(text, name=DEFAULT_SCENARIO)
    p = Path(path)
    return parse_scenario(read_text_file(p, "scenario"), name=p.stem, base_dir=p.parent)


def read_text_file(path: Path, kind: str) -> str:
    """Text of a scenario or sweep file; ConfigError (field ``kind``) if it cannot be read."""
    if path.is_dir():
        raise ConfigError(f"{str(path)!r} is a directory; give a {kind} .toml file", field=kind)
    if not path.is_file():
        raise ConfigError(f"{kind} file {str(path)!r} does not exist", field=kind)
    try:
        return path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"cannot read {str(path)!r}: {exc}", field=kind) from exc


# ------------------------------------------------------------------ building
def build(sc: Scenario) -> tuple[Robot, CyclicController, dict[str, Any]]:
    """Robot, controller and :func:`simulate` keyword arguments for a scenario."""
    robot = load_robot(
        sc.robot.source, package_dirs=list(sc.robot.package_dirs) or None,
        locked_joints=sc.robot.locked_joints, gravity=sc.robot.gravity,
    )
    n = robot.nv
    if sc.cycle.n != n:
        raise ConfigError(f"each point must have {n} joint values (robot {robot.name!r} has {n} joints), "
                          f"got {sc.cycle.n}", field="cycle.points")
    sc.cycle.check_limits(robot.lower, robot.upper)
    opts = dict(sc.controller.options)
    if sc.controller.law == "eps-corrected" and not {"L", "P"} <= set(opts):
        # a model-based law: its corrected maps are computed from the robot here (issue 9)
        from ..control.epsilon import corrected_maps

        extra: dict[str, Any] = {k: _num(opts.pop(k), f"controller.options.{k}") for k in ("scale", "accel_lag")
                                 if k in opts}
        if "form" in opts:
            extra["form"] = _str(opts.pop("form"), "controller.options.form")
        opts.update(corrected_maps(robot, sc.cycle, sc.controller.eps, basis=sc.controller.basis, **extra))
    ctrl = CyclicController(sc.cycle, gain=sc.controller.gain, basis=sc.controller.basis, law=sc.controller.law,
                            law_options=opts)
    dist = None
    if sc.disturbance is not None:
        dist = PeriodicTorque.build(n, **sc.disturbance)
    inner = None
    if sc.sensors is not None:
        # sensor faults (issue 8): z is estimated from an encoder read at every step
        from ..inner import EncoderMeasurement, HighGainLoop
        from ..sensors import Encoder

        enc_keys = ("resolution", "noise_std", "dropout", "seed")
        encoder = Encoder(**{k: v for k, v in sc.sensors.items() if k in enc_keys})
        fit = {k: v for k, v in sc.sensors.items() if k in ("window", "degree")}
        inner = EncoderMeasurement(HighGainLoop(sc.controller.eps, n), encoder, dt=sc.simulation.dt, **fit)
    off = sc.simulation.initial_offset
    if off is not None and len(off) != n:
        raise ConfigError(f"must have {n} entries, got {len(off)}", field="simulation.initial_offset")
    kwargs = {
        "cycles": sc.simulation.cycles,
        "eps": sc.controller.eps,
        "dt": sc.simulation.dt,
        "disturbance": dist,
        "initial_offset": None if off is None else np.array(off),
        "record": sc.simulation.record,
        "record_every": sc.simulation.record_every,
        "divergence_bound": sc.simulation.divergence_bound,
        "inner": inner,
        "step": sc.simulation.step,
    }
    return robot, ctrl, kwargs


def overrides(kwargs: dict[str, Any], *, cycles: int | None, record: bool | None) -> dict[str, Any]:
    """Simulation keyword arguments with the CLI's ``--cycles`` and recording applied."""
    out = dict(kwargs)
    if cycles is not None:
        out["cycles"] = cycles
    if record is not None:
        out["record"] = record
    return out


@contextmanager
def step_field() -> Iterator[None]:
    """Re-raise a ``ConfigError`` on the simulator's ``step`` argument as ``simulation.step``."""
    try:
        yield
    except ConfigError as err:
        if err.field != "step":
            raise
        raise ConfigError(err.message, field="simulation.step") from err


def run_scenario(sc: Scenario, *, cycles: int | None = None, progress=None, record: bool | None = None) -> Results:
    """Build and simulate a scenario; ``cycles``/``record`` override the file.

    A scenario with a ``[constraint]`` table runs the hybrid scheme of Section 3
    (:func:`cyclic_arm.hybrid_scenario.run_hybrid`).
    """
    if sc.constraint is not None:
        from .hybrid import run_hybrid

        return run_hybrid(sc, cycles=cycles, progress=progress, record=record)
    robot, ctrl, kwargs = build(sc)
    with step_field():
        res = simulate(robot, ctrl, progress=progress, **overrides(kwargs, cycles=cycles, record=record))
    res.meta["scenario"] = sc.name
    res.meta["slow_radius"] = ctrl.slow_radius()
    return res
