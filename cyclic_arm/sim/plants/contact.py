r"""A real contact for a constrained arm in MuJoCo: a plane body and a sphere on the constrained frame.

The ideal plant of Section 3 keeps the frame exactly on the surface (a bilateral
constraint, the force loop of law (10) solved with the step). A real contact is soft,
unilateral and has friction. :class:`PlaneContact` describes one for a ``[constraint]``
plane n'p = offset: a sphere of radius r centred on the constrained frame, and a MuJoCo
plane geom at n'x = offset − r facing the arm (its normal n), so that the sphere touches
the plane exactly when the frame is on the surface, v(q) = 0. MuJoCo's soft-contact
parameters ``solref`` (time constant [s], damping ratio) and ``solimp`` (impedance
d_min, d_max, width [m], midpoint, power) set the stiffness; ``friction`` is the sliding
coefficient (0: a frictionless contact, ``condim = 1``). ``cone``, ``impratio`` and
``solreffriction`` are MuJoCo's friction-cone options: with sliding friction, the pyramidal
cone and a friction reference as damped as the normal one (``solreffriction`` (0, 0), MuJoCo's
"as solref") make a sliding tip leave the surface (docs/servo.md); an elliptic cone with a
weakly damped friction reference does not.

The normal force χ [N] is read after each step with ``mj_contactForce`` as a force sensor
would read it: the component along n of the force the plane exerts on the arm, so that
χ > 0 is a push of the arm on the surface, the convention of (7) with v = n'p − offset.

The same contact on Drake (the ``"drake"`` plant) is a half-space at the same place and the same
sphere, in Drake's point contact (hydroelastic off): ``contact_stiffness`` [N/m] and
``contact_dissipation`` (Hunt–Crossley) [s/m] are the combined values of the pair, ``friction``
the combined Coulomb coefficient, and ``approximation`` Drake's discrete contact approximation
(``DiscreteContactApproximation``); ``stiction_tolerance`` [m/s] is the slip speed at which Drake's
regularised friction reaches the cone, μχ (``set_stiction_tolerance``; Drake's default 1e-4 m/s),
the v_s of our plant's Coulomb friction (1e-3 m/s there). MuJoCo ignores these Drake settings and Drake ignores
``solref``, ``solimp``, ``cone``, ``impratio`` and ``solreffriction``; the scenario parser
refuses each on the plant that ignores it (the plants' ``keys``).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from typing import Any

import numpy as np

from ...constraint import FrameConstraint, make_constraint
from ...errors import ConfigError
from ...robot import Robot

__all__ = ["APPROXIMATIONS", "CONES", "DEFAULT_DISSIPATION", "DEFAULT_FRICTION", "DEFAULT_SOLIMP", "DEFAULT_SOLREF",
           "DEFAULT_SOLREFFRICTION", "DEFAULT_STICTION", "DEFAULT_STIFFNESS", "PlaneContact", "contact_advice"]

#: MuJoCo's default soft-contact parameters (its ``<geom>``, ``<pair>`` and ``<option>`` defaults).
DEFAULT_SOLREF = (0.02, 1.0)
DEFAULT_SOLIMP = (0.9, 0.95, 0.001, 0.5, 2.0)
DEFAULT_FRICTION = 1.0
DEFAULT_SOLREFFRICTION = (0.0, 0.0)  # (0, 0): the friction dimensions take solref
CONES = ("pyramidal", "elliptic")
#: Drake's discrete contact approximations, by their ``[plant] approximation`` names.
APPROXIMATIONS = ("tamsi", "sap", "similar", "lagged")
#: Drake's point contact of the pair: stiffness [N/m] (0.4 mm deep at 10 N) and Hunt–Crossley dissipation [s/m].
DEFAULT_STIFFNESS = 2.5e4
DEFAULT_DISSIPATION = 10.0
#: Drake's stiction tolerance [m/s] (``MultibodyPlantConfig().stiction_tolerance``).
DEFAULT_STICTION = 1e-4


def _finite(values, count: int, field: str) -> tuple[float, ...]:
    try:
        out = tuple(float(x) for x in values)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"must be {count} numbers, got {values!r}", field=field) from exc
    if len(out) != count or not all(math.isfinite(x) for x in out):
        raise ConfigError(f"must be {count} finite numbers, got {values!r}", field=field)
    return out


def _reference(values, field: str) -> tuple[float, float]:
    """A MuJoCo solref: (time constant > 0 s, damping ratio > 0) or (−stiffness, −damping)."""
    ref = _finite(values, 2, field)
    if not ((ref[0] > 0 and ref[1] > 0) or (ref[0] < 0 and ref[1] <= 0)):
        raise ConfigError(f"must be (time constant > 0 s, damping ratio > 0) or (−stiffness, −damping), "
                          f"got {list(ref)}", field=field)
    return ref


@dataclass(frozen=True)
class PlaneContact:
    """A sphere on ``frame`` against the plane n'p = ``offset``, with MuJoCo's soft-contact settings.

    Args:
        frame: the robot frame the surface constrains (the sphere's centre).
        normal: the plane's unit normal n, pointing from the surface towards the arm.
        offset: n'p on the surface [m].
        radius: the sphere's radius [m].
        solref: (time constant [s] > 0, damping ratio > 0), or two negatives (−stiffness, −damping).
        solimp: (d_min, d_max, width [m], midpoint, power), impedances in (0, 1).
        friction: sliding friction coefficient ≥ 0 (0: frictionless).
        cone: MuJoCo's friction cone, ``"pyramidal"`` (its default) or ``"elliptic"``.
        impratio: ratio of the friction to the normal impedance (> 0; MuJoCo's default 1).
        solreffriction: the friction dimensions' reference, as ``solref``; (0, 0) takes ``solref``.
        approximation: Drake's discrete contact approximation, one of :data:`APPROXIMATIONS`.
        contact_stiffness: Drake's point-contact stiffness of the pair [N/m] > 0.
        contact_dissipation: Drake's Hunt–Crossley dissipation of the pair [s/m] ≥ 0.
        stiction_tolerance: Drake's regularisation of friction [m/s] > 0: the slip speed at the edge
            of the friction cone (TAMSI, "similar" and "lagged" take it; SAP does not).
    """

    frame: str
    normal: tuple[float, float, float]
    offset: float
    radius: float = 0.01
    solref: tuple[float, float] = DEFAULT_SOLREF
    solimp: tuple[float, float, float, float, float] = DEFAULT_SOLIMP
    friction: float = DEFAULT_FRICTION
    cone: str = "pyramidal"
    impratio: float = 1.0
    solreffriction: tuple[float, float] = DEFAULT_SOLREFFRICTION
    approximation: str = "lagged"
    contact_stiffness: float = DEFAULT_STIFFNESS
    contact_dissipation: float = DEFAULT_DISSIPATION
    stiction_tolerance: float = DEFAULT_STICTION

    def __post_init__(self) -> None:
        n = np.asarray(_finite(self.normal, 3, "constraint.normal"))
        if np.linalg.norm(n) < 1e-12:
            raise ConfigError("must not be zero", field="constraint.normal")
        object.__setattr__(self, "normal", tuple(float(x) for x in n / np.linalg.norm(n)))
        if not (isinstance(self.radius, (int, float)) and math.isfinite(self.radius) and 0 < self.radius <= 1):
            raise ConfigError(f"must be in (0, 1] m, got {self.radius!r}", field="plant.contact_radius")
        ref = _reference(self.solref, "plant.solref")
        fref = _finite(self.solreffriction, 2, "plant.solreffriction")
        if fref != (0.0, 0.0):
            fref = _reference(fref, "plant.solreffriction")
        if self.cone not in CONES:
            raise ConfigError(f"must be one of {', '.join(CONES)}, got {self.cone!r}", field="plant.cone")
        imp_ratio = self.impratio
        if isinstance(imp_ratio, bool) or not isinstance(imp_ratio, (int, float)) or not (
                math.isfinite(imp_ratio) and 0 < imp_ratio <= 1e6):
            raise ConfigError(f"must be a number in (0, 1e6], got {imp_ratio!r}", field="plant.impratio")
        imp = _finite(self.solimp, 5, "plant.solimp")
        if not (0 < imp[0] < 1 and 0 < imp[1] < 1 and imp[2] > 0 and 0 < imp[3] < 1 and imp[4] >= 1):
            raise ConfigError(f"must be (d_min, d_max in (0, 1), width > 0 m, midpoint in (0, 1), power >= 1), "
                              f"got {list(imp)}", field="plant.solimp")
        fr = self.friction
        if isinstance(fr, bool) or not isinstance(fr, (int, float)) or not (math.isfinite(fr) and 0 <= fr <= 10):
            raise ConfigError(f"must be a number in [0, 10], got {fr!r}", field="plant.friction")
        if self.approximation not in APPROXIMATIONS:
            raise ConfigError(f"must be one of {', '.join(APPROXIMATIONS)} (Drake's discrete contact "
                              f"approximations), got {self.approximation!r}", field="plant.approximation")
        for name, low in (("contact_stiffness", 0.0), ("contact_dissipation", None), ("stiction_tolerance", 0.0)):
            x = getattr(self, name)
            bad = isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x)
            if bad or (x <= low if low is not None else x < 0) or x > 1e12:
                bound = ({"contact_stiffness": "> 0 N/m", "stiction_tolerance": "> 0 m/s"}[name] if low is not None
                         else ">= 0 s/m")
                raise ConfigError(f"must be a number {bound} (at most 1e12), got {x!r}", field=f"plant.{name}")
            object.__setattr__(self, name, float(x))
        object.__setattr__(self, "solref", ref)
        object.__setattr__(self, "solimp", imp)
        object.__setattr__(self, "solreffriction", fref)
        object.__setattr__(self, "impratio", float(imp_ratio))

    def settings(self, engine: str) -> dict[str, Any]:
        """The settings ``engine`` (``"mujoco"`` or ``"drake"``) uses, for ``Results.meta`` (JSON-able)."""
        if engine == "drake":
            return {"approximation": self.approximation, "stiffness_N_per_m": self.contact_stiffness,
                    "dissipation_s_per_m": self.contact_dissipation, "friction": self.friction,
                    "radius": self.radius,
                    **({"stiction_tolerance_m_per_s": self.stiction_tolerance}
                       if self.stiction_tolerance != DEFAULT_STICTION else {})}
        return {"solref": list(self.solref), "solimp": list(self.solimp), "friction": self.friction,
                "radius": self.radius, "cone": self.cone, "impratio": self.impratio,
                "solreffriction": list(self.solreffriction)}

    def surface(self, robot) -> FrameConstraint:
        """The plane as the constraint v(q) = n'p(q) − offset on ``robot``'s frame (the true surface of the contact)."""
        return make_constraint(robot, "plane", self.frame, normal=np.array(self.normal), offset=self.offset)

    def tip(self, robot: Robot, root: ET.Element) -> tuple[np.ndarray, str]:
        """Where an engine puts the tip sphere: its centre in its link's frame [m], and that link of ``root``.

        ``root`` is the URDF the engine loads; the link is the child of the joint that carries
        the constrained frame in the robot's model.

        Raises:
            ConfigError: an unknown frame, a frame fixed to the base, or a joint without a child link.
        """
        if not robot.model.existFrame(self.frame):
            raise ConfigError(f"unknown frame {self.frame!r}", field="constraint.frame")
        frame = robot.model.frames[robot.model.getFrameId(self.frame)]
        if frame.parentJoint == 0:
            raise ConfigError(f"frame {self.frame!r} is fixed to the base: nothing to constrain",
                              field="constraint.frame")
        joint = robot.model.names[frame.parentJoint]
        link = next((j.find("child").get("link") for j in root.iter("joint")
                     if j.get("name") == joint and j.find("child") is not None), None)
        if link is None:
            raise ConfigError(f"the URDF has no child link of joint {joint!r}", field="constraint.frame")
        return np.array(frame.placement.translation), link

    def plane_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Position [m] and quaternion (w, x, y, z) of the MuJoCo plane geom: its z axis is n."""
        n = np.asarray(self.normal)
        z = np.array([0.0, 0.0, 1.0])
        axis = np.cross(z, n)
        s, c = float(np.linalg.norm(axis)), float(z @ n)
        if s < 1e-12:
            quat = np.array([1.0, 0.0, 0.0, 0.0]) if c > 0 else np.array([0.0, 1.0, 0.0, 0.0])
        else:
            half = 0.5 * math.atan2(s, c)
            quat = np.r_[math.cos(half), math.sin(half) * axis / s]
        return n * (self.offset - self.radius), quat


#: The contacts measured to lift a sliding tip (docs/generated/friction.md: off the surface on 40–80 % of
#: the first interval's ticks at μ = 0.5 and 1, where Drake's "lagged" and TAMSI stay on for every tick).
_LIFTING = {("mujoco", None), ("drake", "sap"), ("drake", "similar")}
_MEASURED = "with sliding friction law (10) failed on every engine at its default contact, docs/generated/friction.md"
#: The engine setting measured to meet the target with sliding friction: a friction regularised below 1 cm/s, whose
#: slope near rest the cycle's update survives, and the tangential feed-forward, without which μ = 1 trips in cycle 1.
_FEEDFORWARD = ("[controller] tangential_feedforward = 0.5 with [plant] stiction_tolerance = 0.01 converges at "
                "μ = 0.5 and 1 (docs/generated/friction_feedforward.md)")


def contact_advice(engine: str, contact: PlaneContact | None, off_share: float) -> str | None:
    """What would work when a constrained run on ``engine`` failed, the tip off the surface ``off_share`` of the run.

    The advice is the measured one of ``docs/generated/friction.md``; None without friction,
    where the contact is not the known cause.
    """
    if contact is None or contact.friction == 0:
        return None
    key = (engine, None if engine == "mujoco" else contact.approximation)
    if key in _LIFTING:
        what = "MuJoCo's convex contact" if engine == "mujoco" else f'Drake\'s "{contact.approximation}" approximation'
        switch = '[plant] engine = "drake", approximation = "lagged"' if engine == "mujoco" else \
            '[plant] approximation = "lagged"'
        return f"{what} lifts a sliding tip; {switch} keeps it on, and friction = 0 converges ({_MEASURED})"
    if off_share < 0.05:
        text = f"the contact kept the tip on; friction = 0 converges ({_MEASURED})"
        if engine == "drake" and contact.approximation == "lagged":
            text += f"; {_FEEDFORWARD}"
        return text
    return f"friction = 0 converges ({_MEASURED})"
