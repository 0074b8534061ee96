"""Scenario support for constrained arms: the ``[constraint]`` table and the hybrid run.

``[constraint]`` keys: ``kind`` ("plane" | "sphere" | "line"), ``frame``, the geometry
(plane: ``normal``, ``offset`` [m]; sphere: ``center`` [m], ``radius`` [m]; line:
``center`` [m] (a point of the line), ``direction``), optional ``friction`` (viscous,
along the surface [N s/m]), ``independent`` (0-based joints used as ζ), and an optional
sub-table ``[constraint.model]`` with the controller's approximate surface (same keys
except ``frame`` and ``friction``; missing keys are taken from the true surface).
``[simulation] step`` picks the step integrator (:data:`~cyclic_arm.hybrid_steps.STEPS`).
``[cycle] forces`` gives χ_k^d [N] per point (numbers when m = 1, or lists of m).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..constraint import FrameConstraint, ViscousFriction, make_constraint
from ..control.hybrid import HybridCycleController
from ..disturbance import PeriodicTorque
from ..errors import ConfigError
from ..results import Results
from ..robot import Robot, load_robot
from ..sim.hybrid import simulate_hybrid

__all__ = ["ConstraintSpec", "build_hybrid", "parse_constraint", "parse_forces", "run_hybrid"]

#: Valid keys of ``[constraint.model]`` (those of ``[constraint]`` are in ``scenario._TABLES``).
_MODEL_KEYS = {"kind", "normal", "center", "radius", "direction", "offset"}
_GEOMETRY = {"plane": ({"normal"}, {"offset"}), "sphere": ({"center", "radius"}, set()),
             "line": ({"center", "direction"}, set())}


@dataclass(frozen=True)
class ConstraintSpec:
    """A validated ``[constraint]`` table: the true surface, friction and the controller's model."""

    kind: str
    frame: str
    geometry: dict[str, Any]
    friction: float = 0.0
    model_kind: str | None = None
    model_geometry: dict[str, Any] | None = None
    independent: tuple[int, ...] | None = None


def _geometry(tab: dict[str, Any], kind: str, prefix: str, base: dict[str, Any] | None = None) -> dict[str, Any]:
    from .core import _num, _vec

    if kind not in _GEOMETRY:
        raise ConfigError(f"unknown kind {kind!r}; valid: {', '.join(_GEOMETRY)}", field=f"{prefix}.kind")
    required, optional = _GEOMETRY[kind]
    allowed = required | optional
    geo: dict[str, Any] = {}
    for key in ("normal", "center", "radius", "direction", "offset"):
        if key not in tab:
            continue
        if key not in allowed:
            raise ConfigError(f"not used by a {kind} (it takes {', '.join(sorted(allowed))})", field=f"{prefix}.{key}")
        if key in ("radius", "offset"):
            geo[key] = _num(tab[key], f"{prefix}.{key}", positive=key == "radius")
        else:
            vec = _vec(tab[key], f"{prefix}.{key}")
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
    from .core import _TABLES, _num, _str

    keys = _TABLES["constraint"]
    if not isinstance(tab, dict):
        raise ConfigError(f"must be a table, got {type(tab).__name__}", field="constraint")
    unknown = sorted(set(tab) - keys)
    if unknown:
        raise ConfigError(f"unknown key {unknown[0]!r}; valid keys: {', '.join(sorted(keys))}",
                          field=f"constraint.{unknown[0]}")
    for key in ("kind", "frame"):
        if key not in tab:
            raise ConfigError("missing key", field=f"constraint.{key}")
    kind = _str(tab["kind"], "constraint.kind")
    frame = _str(tab["frame"], "constraint.frame")
    geo = _geometry(tab, kind, "constraint")
    friction = _num(tab.get("friction", 0.0), "constraint.friction")
    if friction < 0:
        raise ConfigError(f"must be >= 0 N s/m, got {friction}", field="constraint.friction")
    model_kind = model_geo = None
    if "model" in tab:
        mod = tab["model"]
        if not isinstance(mod, dict):
            raise ConfigError("must be a table", field="constraint.model")
        bad = sorted(set(mod) - _MODEL_KEYS)
        if bad:
            raise ConfigError(f"unknown key {bad[0]!r}; valid keys: {', '.join(sorted(_MODEL_KEYS))}",
                              field=f"constraint.model.{bad[0]}")
        model_kind = _str(mod.get("kind", kind), "constraint.model.kind")
        model_geo = _geometry(mod, model_kind, "constraint.model", base=geo if model_kind == kind else None)
    independent = None
    if "independent" in tab:
        raw = tab["independent"]
        if not isinstance(raw, list) or not all(isinstance(i, int) and not isinstance(i, bool) for i in raw):
            raise ConfigError("must be a list of 0-based joint indices", field="constraint.independent")
        independent = tuple(raw)
    return ConstraintSpec(kind, frame, geo, friction, model_kind, model_geo, independent)


def parse_forces(raw: Any, r: int) -> tuple[tuple[float, ...], ...]:
    """Validate ``[cycle] forces``: r numbers, or r lists of m numbers [N]."""
    from .core import _num, _vec

    if not isinstance(raw, list) or len(raw) != r:
        raise ConfigError(f"must have one entry per point ({r})", field="cycle.forces")
    out = []
    for i, item in enumerate(raw):
        if isinstance(item, list):
            out.append(_vec(item, f"cycle.forces[{i}]"))
        else:
            out.append((_num(item, f"cycle.forces[{i}]"),))
    if len({len(x) for x in out}) != 1:
        raise ConfigError("all entries must have the same number of force components", field="cycle.forces")
    return tuple(out)


def _make(robot: Robot, kind: str, frame: str, geo: dict[str, Any]) -> FrameConstraint:
    kwargs = {k: (np.array(v) if isinstance(v, tuple) else v) for k, v in geo.items()}
    return make_constraint(robot, kind, frame, **kwargs)


def build_hybrid(sc) -> tuple[Robot, HybridCycleController, dict[str, Any]]:
    """Robot, hybrid controller and :func:`simulate_hybrid` keyword arguments for a scenario."""
    spec: ConstraintSpec = sc.constraint
    robot = load_robot(sc.robot.source, package_dirs=list(sc.robot.package_dirs) or None,
                       locked_joints=sc.robot.locked_joints, gravity=sc.robot.gravity)
    n = robot.nv
    if sc.cycle.n != n:
        raise ConfigError(f"each point must have {n} joint values (robot {robot.name!r} has {n} joints), "
                          f"got {sc.cycle.n}", field="cycle.points")
    sc.cycle.check_limits(robot.lower, robot.upper)
    true = _make(robot, spec.kind, spec.frame, spec.geometry)
    model = true if spec.model_kind is None else _make(robot, spec.model_kind, spec.frame, spec.model_geometry)
    forces = np.array(sc.forces, dtype=float)
    if forces.shape[1] != true.m:
        raise ConfigError(f"a {spec.kind} has m = {true.m} normal force components per point, got "
                          f"{forces.shape[1]}", field="cycle.forces")
    if model.m != true.m:
        raise ConfigError(f"the model surface must have m = {true.m} rows like the true one, got {model.m}",
                          field="constraint.model.kind")
    ctrl = HybridCycleController(model, sc.cycle.points, forces, sc.cycle.durations, gain=sc.controller.gain,
                                 basis=sc.controller.basis, law=sc.controller.law,
                                 law_options=sc.controller.options, independent=spec.independent)
    dist = PeriodicTorque.build(n, **sc.disturbance) if sc.disturbance is not None else None
    off = sc.simulation.initial_offset
    if off is not None and len(off) != n:
        raise ConfigError(f"must have {n} entries, got {len(off)}", field="simulation.initial_offset")
    kwargs = {
        "constraint": true,
        "cycles": sc.simulation.cycles,
        "eps": sc.controller.eps,
        "dt": sc.simulation.dt,
        "disturbance": dist,
        "tangential": ViscousFriction(true, spec.friction) if spec.friction > 0 else None,
        "initial_offset": None if off is None else np.array(off),
        "record": sc.simulation.record,
        "record_every": sc.simulation.record_every,
        "divergence_bound": sc.simulation.divergence_bound,
        "step": sc.simulation.step,
    }
    return robot, ctrl, kwargs


def run_hybrid(sc, *, cycles: int | None = None, progress=None, record: bool | None = None) -> Results:
    """Build and simulate a constrained scenario; ``cycles``/``record`` override the file."""
    from .core import overrides, step_field

    robot, ctrl, kwargs = build_hybrid(sc)
    with step_field():
        res = simulate_hybrid(robot, ctrl, progress=progress, **overrides(kwargs, cycles=cycles, record=record))
    res.meta["scenario"] = sc.name
    res.meta["slow_radius"] = ctrl.slow_radius()
    res.meta["friction"] = sc.constraint.friction
    return res
