"""The typed form of a scenario: frozen settings, validated when the file is parsed."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..cycle import Cycle
from ..robot.payload import Payload
from ..sim.options import RunOptions

__all__ = ["ConstraintSpec", "ControllerSpec", "RobotSpec", "Scenario", "TaskSpaceCycle", "VizSpec"]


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
    coulomb: float = 0.0


@dataclass(frozen=True)
class TaskSpaceCycle:
    """A cycle given in task space (``[cycle] positions``) and the joint points found for it.

    Attributes:
        frame: the frame placed at the positions.
        positions: as given: 3-D points [m] in the base frame, or plane coordinates (u, w) [m].
        targets: (r, 3) the 3-D points [m] in the base frame.
        orientations: r (roll, pitch, yaw) [rad], or None (position only).
        seed: the configuration the first point started from [rad], or None.
        joint_points: (r, nv) the joint points found [rad].
        residuals: (r,) |p(q_k) − p_k| [m] at the joint points.
    """

    frame: str
    positions: tuple[tuple[float, ...], ...]
    targets: tuple[tuple[float, ...], ...]
    orientations: tuple[tuple[float, ...], ...] | None
    seed: tuple[float, ...] | None
    joint_points: tuple[tuple[float, ...], ...]
    residuals: tuple[float, ...]

    def summary(self) -> dict[str, Any]:
        """Plain data for summary.json."""
        return {"frame": self.frame, "positions": [list(p) for p in self.positions],
                "targets": [list(p) for p in self.targets],
                "orientations": None if self.orientations is None else [list(o) for o in self.orientations],
                "seed": None if self.seed is None else list(self.seed),
                "joint_points": [list(q) for q in self.joint_points], "residuals": list(self.residuals)}


@dataclass(frozen=True)
class RobotSpec:
    """``[robot]``: a bundled/example-robot-data ``name`` or a ``urdf`` path."""

    source: str
    package_dirs: tuple[str, ...] = ()
    locked_joints: tuple[str, ...] = ()
    gravity: bool = True


@dataclass(frozen=True)
class ControllerSpec:
    """``[controller]``: ε, gain E_k = gain·I, basis, law name and law options.

    ``tangential_feedforward`` is k ∈ [0, 1] of law (10)'s feed-forward of the measured
    tangential reaction (a hybrid cycle on a surface with friction; docs/servo.md).
    """

    eps: float = 1e-3
    gain: float = 0.5
    basis: str = "poly3"
    law: str = "paper"
    options: dict[str, Any] = field(default_factory=dict)
    tangential_feedforward: float = 0.0


@dataclass(frozen=True)
class VizSpec:
    """``[viz]``: what the viewers draw (``--viz``, ``--html``); nothing here changes the run.

    Attributes:
        frames: the frames whose paths are traced, each a frame of the robot; None traces
            the viewers' default (the last frame on a chain, every leaf frame on a tree).
    """

    frames: tuple[str, ...] | None = None

    @classmethod
    def parse(cls, tab: dict[str, Any], frame_names: list[str]) -> VizSpec:
        """Validate a ``[viz]`` table (keys already checked) against the robot's ``frame_names``.

        Raises:
            ConfigError: ``frames`` is not a non-empty list of strings, or names a frame the
                robot does not have (the message names it and lists the valid frames).
        """
        from ..errors import ConfigError
        from .fields import strings

        if "frames" not in tab:
            return cls()
        frames = strings(tab["frames"], "viz.frames")
        if not frames:
            raise ConfigError("must name at least one frame", field="viz.frames")
        valid = set(frame_names)
        for i, name in enumerate(frames):
            if name not in valid:
                raise ConfigError(f"unknown frame {name!r}; valid frames: {', '.join(frame_names)}",
                                  field=f"viz.frames[{i}]")
        return cls(tuple(dict.fromkeys(frames)))


@dataclass(frozen=True)
class Scenario:
    """A validated scenario; ``disturbance``, ``constraint`` and ``viz`` are None when their table is absent.

    ``simulation`` is the ``[simulation]`` table as :class:`~cyclic_arm.sim.RunOptions`, key by key
    (its ``eps`` is filled in from ``[controller]`` when the scenario is built).

    ``forces`` holds ``[cycle] forces`` (χ_k^d [N], r tuples of m) for a constrained arm; ``task``
    the requested positions when the cycle was given in task space; ``contact`` the ``[plant]``
    soft-contact settings (``solref``, ``solimp``, ``friction``, ``contact_radius``) of a
    MuJoCo contact; ``payload`` the ``[plant] payload`` the plant carries and the controller's
    model does not know.
    """

    name: str
    robot: RobotSpec
    cycle: Cycle
    controller: ControllerSpec
    simulation: RunOptions
    disturbance: dict[str, Any] | None = None
    base_dir: Path = Path(".")
    sensors: dict[str, Any] | None = None
    constraint: ConstraintSpec | None = None
    forces: tuple[tuple[float, ...], ...] | None = None
    task: TaskSpaceCycle | None = None
    plant: str = "pinocchio"
    viz: VizSpec | None = None
    contact: dict[str, Any] | None = None
    payload: Payload | None = None

    def with_viz(self, tab: dict[str, Any], frame_names: list[str]) -> Scenario:
        """This scenario with its ``[viz]`` table ``tab``, checked against the robot's ``frame_names``."""
        from dataclasses import replace

        return replace(self, viz=VizSpec.parse(tab, frame_names))
