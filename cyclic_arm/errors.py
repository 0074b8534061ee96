"""Exception classes of cyclic_arm.

Every error the library raises on bad input derives from :class:`CyclicArmError`.
Where the problem is a bad value, the class also derives from :class:`ValueError`,
so ``except ValueError`` keeps working.

Each error may carry ``field``, the name of the scenario or API field at fault;
the CLI prints ``field: message`` on one line.
"""

from __future__ import annotations


class CyclicArmError(Exception):
    """Base class of every error raised by cyclic_arm.

    Args:
        message: what went wrong and, where possible, what to do about it.
        field: dotted name of the offending input (e.g. ``"cycle.durations"``), if any.
    """

    def __init__(self, message: str, *, field: str | None = None) -> None:
        super().__init__(message)
        self.field = field
        self.message = message

    def __str__(self) -> str:
        return f"{self.field}: {self.message}" if self.field else self.message


class ConfigError(CyclicArmError, ValueError):
    """A scenario or API argument has a wrong type, shape or value."""


class RobotNotFound(CyclicArmError, LookupError):
    """A robot name, frame or joint name is unknown; the message lists valid names."""


class RobotModelError(CyclicArmError, ValueError):
    """A robot description cannot be parsed or gives unusable dynamics."""


class BasisError(CyclicArmError, ValueError):
    """A control basis makes P_k singular or ill-conditioned."""


class GainError(CyclicArmError, ValueError):
    """An update-law gain does not give a geometrically stable slow closed loop."""


class ConstraintError(CyclicArmError, ValueError):
    """A constraint is rank-deficient or a point cannot be projected onto it."""


class SimulationError(CyclicArmError, RuntimeError):
    """The simulation cannot proceed (e.g. non-finite dynamics at the first step)."""


class VizError(CyclicArmError, RuntimeError):
    """The viewer cannot start or reach its meshcat server, or a browser cannot render."""


class NativeBuildError(CyclicArmError, RuntimeError):
    """A compiled kernel cannot be built or loaded (no compiler, no headers, or the compiler failed)."""


class LeftChartError(SimulationError):
    """The arm left the chart's domain: its dependent block J̃_D became singular or changed sign.

    Attributes:
        q: the configuration where it happened [rad], as a tuple.
    """

    def __init__(self, q, message: str = "the arm left the chart's domain") -> None:
        super().__init__(message, field="constraint.independent")
        self.q = tuple(float(v) for v in q)  # a copy: q is often a view of a live state


class UnitsWarning(UserWarning):
    """A value that is legal but looks like it was given in the wrong unit (e.g. degrees for radians)."""
