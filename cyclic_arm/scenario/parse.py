"""Scenario files: TOML -> a validated :class:`~.spec.Scenario`.

A scenario has the tables ``[robot]``, ``[cycle]``, ``[controller]``, optional
``[disturbance]``, ``[simulation]``, ``[sensors]`` (sensor faults: an encoder with
quantisation, noise and dropped samples) and ``[constraint]`` (a constrained arm,
Section 3; then ``[cycle] forces`` is required). Every value is checked here, and every
problem raises :class:`~cyclic_arm.errors.ConfigError` naming the field (``table.key``).
Unknown keys are refused, so a typo never passes silently. Nothing is ``eval``-ed.
The keys are listed in docs/scenario.md.
"""

from __future__ import annotations

import tomllib
from dataclasses import replace
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from ..cycle import Cycle
from ..errors import ConfigError
from ..inner.tangential import check_feedforward_gain
from ..robot.payload import Payload
from ..sim.options import RunOptions
from ..sim.plants import PLANTS
from ..sim.steps import step_names
from .fields import (
    GEOMETRY,
    MAX_FILE_BYTES,
    MODEL_KEYS,
    TABLES,
    check_document,
    number,
    per_joint,
    string,
    strings,
    table,
    vector,
)
from .spec import ConstraintSpec, ControllerSpec, RobotSpec, Scenario
from .task import parse_task, resolve_task

__all__ = ["DEFAULT_SCENARIO", "load_scenario", "parse_constraint", "parse_forces", "parse_scenario",
           "read_text_file", "scenario_warnings", "with_plant"]

#: Name of the embedded default scenario (the paper's two-link arm on its cycle).
DEFAULT_SCENARIO = "two_link_paper"


def parse_scenario(
    text: str, *, name: str = "scenario", base_dir: str | Path = ".", ignore_tables: tuple[str, ...] = (),
    source: str | None = None, plant: str | None = None,
) -> Scenario:
    """Parse and validate scenario TOML ``text``; relative paths resolve against ``base_dir``.

    ``source`` (the file's path) names the text in a refusal of its size or nesting depth.

    ``plant`` (the command line's ``--plant``) replaces ``[plant] engine``: the ``[plant]``
    keys are checked against that plant (a key it does not take is refused naming ``plant``,
    a table it cannot run naming ``--plant``).

    ``ignore_tables`` names extra top-level tables that a caller reads itself (e.g. a
    sweep file's ``[sweep]``); they are skipped instead of refused.
    """
    check_document(text, "scenario", source=source)
    override = plant
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"malformed TOML: {exc}", field="scenario") from exc
    doc = {k: v for k, v in doc.items() if k not in ignore_tables}
    unknown = sorted(set(doc) - set(TABLES))
    if unknown:
        raise ConfigError(f"unknown table; valid tables: {', '.join(sorted(TABLES))}", field=unknown[0])

    rob = table(doc, "robot", True)
    if ("name" in rob) == ("urdf" in rob):
        raise ConfigError("give exactly one of 'name' or 'urdf'", field="robot")
    source = string(rob["name"], "robot.name") if "name" in rob else string(rob["urdf"], "robot.urdf")
    base = Path(base_dir)
    if "urdf" in rob and not Path(source).is_absolute():
        source = str((base / source).resolve())
    gravity = rob.get("gravity", True)
    if not isinstance(gravity, bool):
        raise ConfigError(f"must be true or false, got {gravity!r}", field="robot.gravity")
    pkg = tuple(str((base / p).resolve()) for p in strings(rob.get("package_dirs", []), "robot.package_dirs"))
    robot = RobotSpec(source, pkg, strings(rob.get("locked_joints", []), "robot.locked_joints"), gravity)

    cyc = table(doc, "cycle", True)
    if ("points" in cyc) == ("positions" in cyc):
        raise ConfigError("give exactly one of 'points' (joint values [rad]) or 'positions' (a frame's [m])",
                          field="cycle")
    if "durations" not in cyc:
        raise ConfigError("missing key", field="cycle.durations")
    for key in ("frame", "orientations", "seed"):
        if key in cyc and "positions" not in cyc:
            raise ConfigError("only used with 'positions'", field=f"cycle.{key}")
    if "points" in cyc:
        pts_raw = cyc["points"]
        if not isinstance(pts_raw, list) or not pts_raw:
            raise ConfigError("must be a non-empty list of joint vectors", field="cycle.points")
        pts = [vector(p, f"cycle.points[{i}]") for i, p in enumerate(pts_raw)]
        if len({len(p) for p in pts}) != 1:
            raise ConfigError(f"all points must have the same length, got {[len(p) for p in pts]}",
                              field="cycle.points")
        r = len(pts)
        _check_points(r, len(pts[0]))
    else:
        request = parse_task(cyc)
        r = len(request.positions)
    durs = vector(cyc["durations"], "cycle.durations")
    if len(durs) != r:
        raise ConfigError(f"must have one entry per point ({r}), got {len(durs)}", field="cycle.durations")
    for i, d in enumerate(durs):
        if d <= 0:
            raise ConfigError(f"must be > 0 s, got {d}", field=f"cycle.durations[{i}]")

    def _eps(val: Any) -> float | str:
        """ε [s/(kg m²)], or "auto": a fraction of the predicted largest ε, resolved with the robot by build."""
        if isinstance(val, str):
            if val != "auto":
                raise ConfigError(f'must be a number > 0 or "auto", got {val!r}', field="controller.eps")
            return val
        return number(val, "controller.eps", positive=True)

    ctl = table(doc, "controller", False)
    opts = ctl.get("options", {})
    if not isinstance(opts, dict):
        raise ConfigError("must be a table of law options", field="controller.options")
    controller = ControllerSpec(
        # "auto": a fraction of the predicted largest ε, resolved with the robot by scenario.build
        eps=_eps(ctl.get("eps", 1e-3)),
        gain=number(ctl.get("gain", 0.5), "controller.gain"),
        basis=string(ctl.get("basis", "poly3"), "controller.basis"),
        law=string(ctl.get("law", "paper"), "controller.law"),
        options=dict(opts),
        tangential_feedforward=check_feedforward_gain(ctl.get("tangential_feedforward", 0.0)),
    )

    dis = table(doc, "disturbance", False)
    disturbance = None
    if "disturbance" in doc:
        disturbance = {
            k: (per_joint(v, f"disturbance.{k}") if k != "period" else number(v, "disturbance.period", positive=True))
            for k, v in dis.items()
        }

    sim = table(doc, "simulation", False)
    off = sim.get("initial_offset")
    for key in ("record", "start_in_equilibrium"):
        if key in sim and not isinstance(sim[key], bool):
            raise ConfigError(f"must be true or false, got {sim[key]!r}", field=f"simulation.{key}")
    record = sim.get("record", False)
    optional = {key: vector(sim[key], f"simulation.{key}") for key in ("q0", "initial_force") if key in sim}
    optional.update({key: number(sim[key], f"simulation.{key}", positive=True) for key in ("max_memory", "max_steps")
                     if key in sim})
    simulation = RunOptions(
        cycles=number(sim.get("cycles", 40), "simulation.cycles", positive=True, integer=True),
        dt=number(sim.get("dt", 1e-3), "simulation.dt", positive=True),
        initial_offset=None if off is None else vector(off, "simulation.initial_offset"),
        record=record,
        record_every=number(sim.get("record_every", 10), "simulation.record_every", positive=True, integer=True),
        divergence_bound=number(sim.get("divergence_bound", 50.0), "simulation.divergence_bound", positive=True),
        step=string(sim.get("step", "auto"), "simulation.step"),
        divergence_growth=number(sim.get("divergence_growth", 10.0), "simulation.divergence_growth", positive=True),
        start_in_equilibrium=sim.get("start_in_equilibrium", True),
        **optional,
    )
    sensors = None
    if "sensors" in doc:
        sen = table(doc, "sensors", False)
        sensors = {k: number(v, f"sensors.{k}", integer=k in ("seed", "degree")) for k, v in sen.items()}
        _check_sensors(sensors, float(sum(durs)))
    constraint, forces = None, None
    if "constraint" in doc:
        constraint = parse_constraint(doc["constraint"])
        if "forces" not in cyc:
            raise ConfigError("missing key (a [constraint] scenario needs the normal forces χ_k^d [N])",
                              field="cycle.forces")
        forces = parse_forces(cyc["forces"], r)
    elif "forces" in cyc:
        raise ConfigError("forces are only used with a [constraint] table", field="cycle.forces")
    task = None
    if "positions" in cyc:
        pts, task = resolve_task(request, robot, constraint)
    cycle = Cycle(np.array(pts), np.array(durs))
    valid = step_names("hybrid" if constraint is not None else "free")
    if simulation.step not in valid:
        raise ConfigError(f"unknown step {simulation.step!r}; valid{' with a [constraint] table' * bool(constraint)}: "
                          f"{', '.join(valid)}", field="simulation.step")
    plant_tab = table(doc, "plant", False)
    plant = string(plant_tab.get("engine", "pinocchio"), "plant.engine")
    contact = {k: (tuple(v) if isinstance(v, list) else v) for k, v in plant_tab.items()
               if k not in ("engine", "payload")} or None
    payload = parse_payload(plant_tab["payload"]) if "payload" in plant_tab else None
    if controller.tangential_feedforward and constraint is None:
        raise ConfigError("feeds forward the tangential reaction of a surface: it needs a [constraint] table",
                          field="controller.tangential_feedforward")
    sc = Scenario(name, robot, cycle, controller, simulation, disturbance, base, sensors, constraint, forces, task,
                  contact=contact, payload=payload)
    if "viz" in doc:  # the viewers' [viz] table; its frames are checked against the robot (loaded only then)
        from .build import load_scenario_robot
        sc = sc.with_viz(table(doc, "viz", False), load_scenario_robot(robot).frame_names)
    if override is not None:  # the command line's plant decides which [plant] keys are allowed
        return with_plant(sc, override)
    return with_plant(sc, plant, field="plant.engine")


#: Largest seed of the sensor noise generator (numpy takes non-negative integers; 64 bits).
MAX_SEED = 2**64 - 1
#: Largest fit degree of the measured inner loop: beyond it the fit is ill-conditioned.
MAX_DEGREE = 10


def _check_sensors(sensors: dict[str, float], period: float) -> None:
    """Ranges of the ``[sensors]`` values that the number check alone lets through."""
    seed = sensors.get("seed")
    if seed is not None and not 0 <= seed <= MAX_SEED:
        raise ConfigError(f"must be an integer in [0, 2**64 - 1], got {seed!r}", field="sensors.seed")
    degree = sensors.get("degree")
    if degree is not None and not 2 <= degree <= MAX_DEGREE:
        raise ConfigError(f"must be an integer in [2, {MAX_DEGREE}], got {degree!r}", field="sensors.degree")
    window = sensors.get("window")
    if window is not None and not 0 < window <= period:
        raise ConfigError(f"must be > 0 s and at most the cycle period T = {period:g} s (the fit window holds "
                          f"window/dt readings), got {window!r}", field="sensors.window")


def _check_points(r: int, n: int) -> None:
    """Refuse a cycle whose lifted form would not fit the memory budget.

    The controller's design builds the lifted maps of the whole cycle, about four dense
    (r·3n)² matrices of doubles (3n slow-state columns per point).
    """
    from ..sim.budget import format_bytes, limits

    need = 4 * (r * 3 * n) ** 2 * 8
    mem, _ = limits()
    if need > mem:
        raise ConfigError(f"{r} points need about {format_bytes(need)} for the lifted form, over the limit of "
                          f"{format_bytes(mem)} (set CYCLIC_ARM_MAX_MEMORY [bytes] to raise it)",
                          field="cycle.points")


#: The keys of ``[plant] payload``.
PAYLOAD_KEYS = {"frame", "mass", "com"}


def parse_payload(tab: Any) -> Payload:
    """``[plant] payload = { frame = "tool0", mass = 0.5, com = [0, 0, 0.05] }``: mass [kg], com [m] in the frame."""
    fld = "plant.payload"
    if not isinstance(tab, dict):
        raise ConfigError(f"must be a table {{ frame, mass, com }}, got {type(tab).__name__}", field=fld)
    unknown = sorted(set(tab) - PAYLOAD_KEYS)
    if unknown:
        raise ConfigError(f"unknown key {unknown[0]!r}; valid keys: com, frame, mass", field=f"{fld}.{unknown[0]}")
    for key in ("frame", "mass"):
        if key not in tab:
            raise ConfigError("missing key", field=f"{fld}.{key}")
    com = vector(tab["com"], f"{fld}.com") if "com" in tab else (0.0, 0.0, 0.0)
    return Payload(string(tab["frame"], f"{fld}.frame"), number(tab["mass"], f"{fld}.mass"), com)


def with_plant(sc: Scenario, engine: str, *, field: str = "--plant") -> Scenario:
    """``sc`` run on the plant ``engine``; refuses what that plant cannot run (naming ``field``).

    The plant's class in :data:`~cyclic_arm.sim.plants.PLANTS` says what it can run (its
    capabilities) and which ``[plant]`` keys it takes.
    """
    if engine not in PLANTS:
        raise ConfigError(f"unknown engine {engine!r}; valid: {', '.join(PLANTS)}", field=field)
    cls = PLANTS[engine]
    extra = sorted(set(sc.contact or {}) - cls.keys)
    if extra:
        takers = [name for name, other in PLANTS.items() if set(extra) <= other.keys]
        if cls.can("plane-contact"):  # an engine with a contact of its own: the key is another engine's
            where = f'set [plant] engine = "{takers[0]}"' if takers else "no plant takes them all"
            verb = "is not a setting" if len(extra) == 1 else "are not settings"
            raise ConfigError(f"[plant] {', '.join(extra)} {verb} of the {engine} plant's contact ({where})",
                              field="plant")
        raise ConfigError(f"[plant] {', '.join(extra)} set(s) a MuJoCo contact or its servo's law; the {engine} "
                          f"plant's surface is rigid (set [plant] engine = \"{(takers or ['mujoco'])[0]}\")",
                          field="plant")
    if sc.constraint is not None:
        if not cls.can("surface"):
            if not cls.can("plane-contact"):
                raise ConfigError(f"the {engine} plant runs free arms only, not a [constraint]", field=field)
            if sc.constraint.kind != "plane":
                raise ConfigError(f"the {engine} plant models a [constraint] plane only, not a {sc.constraint.kind}",
                                  field=field)
            from .build import contact_of, force_law_of

            contact_of(sc)  # its values are checked here, before any run
            force_law_of(sc)
        if sc.controller.tangential_feedforward and not (cls.can("tangential") or cls.can("tangential-reading")):
            raise ConfigError(f"controller.tangential_feedforward needs the tangential force read at the tool, "
                              f"which the {engine} plant does not report; it runs on the pinocchio plant",
                              field=field)
        for key, what in (("friction", "viscous"), ("coulomb", "Coulomb")):
            if getattr(sc.constraint, key) and not cls.can("tangential"):
                raise ConfigError(f"constraint.{key} is our plant's {what} friction; on {engine} set "
                                  "[plant] friction (the contact's sliding friction)", field=field)
    elif sc.contact is not None:
        raise ConfigError("[plant] contact settings need a [constraint] plane", field="plant")
    if sc.payload is not None and not cls.can("payload"):
        raise ConfigError(f"the {engine} plant carries no payload", field="plant.payload")
    if sc.sensors is not None and not cls.can("inner-loops"):
        raise ConfigError(f"[sensors] are simulated on the pinocchio plant only, not on {engine}", field=field)
    if sc.simulation.step != "auto" and not cls.can("step-loops"):
        raise ConfigError(f"[simulation] step chooses our own step loops; the {engine} plant steps itself",
                          field=field)
    return replace(sc, plant=engine)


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


def load_scenario(path: str | Path, *, plant: str | None = None) -> Scenario:
    """Read and validate a scenario file (or the embedded default by name); ``plant`` as in :func:`parse_scenario`."""
    if str(path) == DEFAULT_SCENARIO:
        text = resources.files("cyclic_arm").joinpath(f"scenarios/{DEFAULT_SCENARIO}.toml").read_text()
        return parse_scenario(text, name=DEFAULT_SCENARIO, plant=plant)
    p = Path(path)
    return parse_scenario(read_text_file(p, "scenario"), name=p.stem, base_dir=p.parent, source=str(p), plant=plant)


def read_text_file(path: Path, kind: str) -> str:
    """Text of a scenario or sweep file; ConfigError (field ``kind``) if it cannot be read.

    Read through :func:`~cyclic_arm.io.read_regular_file`: one descriptor, a regular file only (a
    FIFO or a device such as ``/dev/zero`` is refused for what it is, never read), at most
    ``MAX_FILE_BYTES`` (the parser needs about 15 times the file in memory).
    """
    from ..io import FileRefused, read_regular_file

    if path.is_dir():
        raise ConfigError(f"{str(path)!r} is a directory; give a {kind} .toml file", field=kind)
    try:
        data = read_regular_file(path, limit=MAX_FILE_BYTES)
    except FileNotFoundError:
        raise ConfigError(f"{kind} file {str(path)!r} does not exist", field=kind) from None
    except FileRefused as exc:
        raise ConfigError(f"{kind} file {exc}", field=kind) from exc
    except OSError as exc:
        raise ConfigError(f"cannot read {str(path)!r}: {exc.strerror or exc}", field=kind) from exc
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"cannot read {str(path)!r}: not UTF-8 text ({exc.reason} at byte {exc.start})",
                          field=kind) from exc


def _geometry(tab: dict[str, Any], kind: str, prefix: str, base: dict[str, Any] | None = None) -> dict[str, Any]:
    """The geometry keys of a surface ``kind``; missing ones taken from ``base`` (the true surface)."""
    if kind not in GEOMETRY:
        raise ConfigError(f"unknown kind {kind!r}; valid: {', '.join(GEOMETRY)}", field=f"{prefix}.kind")
    required, optional = GEOMETRY[kind]
    allowed = required | optional
    geo: dict[str, Any] = {}
    for key in ("normal", "center", "radius", "direction", "offset"):
        if key not in tab:
            continue
        if key not in allowed:
            raise ConfigError(f"not used by a {kind} (it takes {', '.join(sorted(allowed))})", field=f"{prefix}.{key}")
        if key in ("radius", "offset"):
            geo[key] = number(tab[key], f"{prefix}.{key}", positive=key == "radius")
        else:
            vec = vector(tab[key], f"{prefix}.{key}")
            if len(vec) != 3:
                raise ConfigError(f"must have 3 entries (x, y, z), got {len(vec)}", field=f"{prefix}.{key}")
            if key in ("normal", "direction") and not np.any(vec):
                raise ConfigError("must be a non-zero vector", field=f"{prefix}.{key}")
            geo[key] = vec
    if base is not None:
        for key, val in base.items():
            if key in allowed:
                geo.setdefault(key, val)
    missing = sorted(required - set(geo))
    if missing:
        raise ConfigError(f"a {kind} needs {', '.join(sorted(required))}", field=f"{prefix}.{missing[0]}")
    return geo


def parse_constraint(tab: Any) -> ConstraintSpec:
    """Validate a ``[constraint]`` table (every problem names its field)."""
    keys = TABLES["constraint"]
    if not isinstance(tab, dict):
        raise ConfigError(f"must be a table, got {type(tab).__name__}", field="constraint")
    unknown = sorted(set(tab) - keys)
    if unknown:
        raise ConfigError(f"unknown key {unknown[0]!r}; valid keys: {', '.join(sorted(keys))}",
                          field=f"constraint.{unknown[0]}")
    for key in ("kind", "frame"):
        if key not in tab:
            raise ConfigError("missing key", field=f"constraint.{key}")
    kind = string(tab["kind"], "constraint.kind")
    frame = string(tab["frame"], "constraint.frame")
    geo = _geometry(tab, kind, "constraint")
    friction = number(tab.get("friction", 0.0), "constraint.friction")
    if friction < 0:
        raise ConfigError(f"must be >= 0 N s/m, got {friction}", field="constraint.friction")
    coulomb = number(tab.get("coulomb", 0.0), "constraint.coulomb")
    if coulomb < 0:
        raise ConfigError(f"must be >= 0 (a friction coefficient), got {coulomb}", field="constraint.coulomb")
    model_kind = model_geo = None
    if "model" in tab:
        mod = tab["model"]
        if not isinstance(mod, dict):
            raise ConfigError("must be a table", field="constraint.model")
        bad = sorted(set(mod) - MODEL_KEYS)
        if bad:
            raise ConfigError(f"unknown key {bad[0]!r}; valid keys: {', '.join(sorted(MODEL_KEYS))}",
                              field=f"constraint.model.{bad[0]}")
        model_kind = string(mod.get("kind", kind), "constraint.model.kind")
        model_geo = _geometry(mod, model_kind, "constraint.model", base=geo if model_kind == kind else None)
    independent = None
    if "independent" in tab:
        raw = tab["independent"]
        if not isinstance(raw, list) or not all(isinstance(i, int) and not isinstance(i, bool) for i in raw):
            raise ConfigError("must be a list of 0-based joint indices", field="constraint.independent")
        independent = tuple(raw)
    return ConstraintSpec(kind, frame, geo, friction, model_kind, model_geo, independent, coulomb=coulomb)


def parse_forces(raw: Any, r: int) -> tuple[tuple[float, ...], ...]:
    """Validate ``[cycle] forces``: r numbers, or r lists of m numbers [N]."""
    if not isinstance(raw, list) or len(raw) != r:
        raise ConfigError(f"must have one entry per point ({r})", field="cycle.forces")
    out = []
    for i, item in enumerate(raw):
        if isinstance(item, list):
            out.append(vector(item, f"cycle.forces[{i}]"))
        else:
            out.append((number(item, f"cycle.forces[{i}]"),))
    if len({len(x) for x in out}) != 1:
        raise ConfigError("all entries must have the same number of force components", field="cycle.forces")
    return tuple(out)
