"""The typed form of a scenario: frozen settings, validated when the file is parsed."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..cycle import Cycle

__all__ = ["ConstraintSpec", "ControllerSpec", "RobotSpec", "Scenario", "SimulationSpec"]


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

    ``step`` is ``simulate``'s (:func:`cyclic_arm.sim.steps.step_names` ``("free")``) or, with a
    ``[constraint]`` table, ``simulate_hybrid``'s (``step_names("hybrid")``).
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
    constraint: ConstraintSpec | None = None
    forces: tuple[tuple[float, ...], ...] | None = None
