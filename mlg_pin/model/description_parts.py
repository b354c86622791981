"""The parts of a gear description, as plain data: a parameter, a value that is a number or a
parameter's name, an attachment point, a loop closure, the force elements, the over-centre angle,
its stops, the locked states and the roles.  ``mlg_pin.model.description`` reads them from the
file (its docstring says what each element means)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..units import UNITS


@dataclass(frozen=True)
class Parameter:
    name: str
    value: float            # SI
    unit: str               # unit as written in the file (deg stays "deg" for display)
    minimum: float | None
    description: str

    @property
    def si_unit(self) -> str:
        return UNITS[self.unit][1]

    def display_value(self) -> float:
        """Value in the file's unit (degrees for an angle written in degrees)."""
        return self.value / UNITS[self.unit][0]


@dataclass(frozen=True)
class ValueRef:
    """An attribute that is either a number or the name of a parameter."""
    parameter: str | None
    constant: float = 0.0

    def resolve(self, values: dict[str, float]) -> float:
        return values[self.parameter] if self.parameter is not None else self.constant


@dataclass(frozen=True)
class Attachment:
    """A point on a link: from + distance * unit(toward - from), link-frame coordinates."""
    link: str
    origin: np.ndarray      # the 'from' point, link frame
    direction: np.ndarray   # unit vector, link frame
    distance: ValueRef
    from_name: str
    toward_name: str

    def local_point(self, values: dict[str, float]) -> np.ndarray:
        return self.origin + self.distance.resolve(values) * self.direction


@dataclass(frozen=True)
class LoopClosure:
    name: str
    link1: str
    placement1: tuple[np.ndarray, np.ndarray]   # (xyz, rpy) w.r.t. link1's frame
    link2: str
    placement2: tuple[np.ndarray, np.ndarray]
    redundant_axis_of: str | None


@dataclass(frozen=True)
class TwoPointElement:
    name: str
    kind: str                       # "spring" | "actuator"
    ends: tuple[Attachment, Attachment]
    stiffness: ValueRef | None = None
    free_length: ValueRef | None = None
    force: ValueRef | None = None
    action: str = "push"            # actuators: "push" drives the ends apart
    role: str = ""                  # "unlock" (actuator), "lock" (spring), or "" (see Roles)


@dataclass(frozen=True)
class JointMoment:
    name: str
    joint: str
    moment: ValueRef
    role: str = ""                  # "retraction", or "" (see Roles)


@dataclass(frozen=True)
class Uplock:
    """The up-lock: it engages the strut when ``joint`` reaches ``angle`` (rad), the end of the
    retraction stage."""
    joint: str
    angle: ValueRef


@dataclass(frozen=True)
class OvercentreAngle:
    lower_link: str
    upper_link: str
    knee: str


@dataclass(frozen=True)
class Stop:
    name: str
    coordinate: str
    lower: ValueRef


#: what the retraction moment does to leave a locked state: its sign (M_act > 0 retracts)
UNLOCKS_TOWARD = {"retraction": 1.0, "extension": -1.0}


@dataclass(frozen=True)
class LockedState:
    """A state the gear is held in.  ``kind`` "lock_links": the lock links rest on ``stop`` in the
    assembly reached from the retraction joint at the angle ``near``; "catch": the up-lock catch
    holds the strut at ``angle`` (no lock links, so no critical unlock force).  ``unlocks_toward``
    says which way the retraction moment leaves it ("retraction": M_act > 0, "extension": M_act <
    0); ``implicit``: not written in the file (a file without ``<mlg:locked_state>``)."""
    name: str
    kind: str
    stop: Stop | None
    near: ValueRef | None
    angle: ValueRef | None
    unlocks_toward: str
    implicit: bool

    @property
    def moment_sign(self) -> float:
        """+1 if a positive retraction moment loads the stay away from this lock, -1 if a negative."""
        return UNLOCKS_TOWARD[self.unlocks_toward]


@dataclass(frozen=True)
class Roles:
    """What the analyses need, by what it does rather than by name: which attribute of which
    element is the unlock force, the retraction moment (and the strut joint it turns: theta1 is
    that joint's angle), the lowest over-centre angle the stop allows, the strut angle at the
    up-lock, and the lock spring.  ``None`` where the file has no such element."""
    unlock_force: ValueRef | None
    retraction_moment: ValueRef | None
    retraction_joint: str | None
    stop_angle: ValueRef | None
    retracted_angle: ValueRef | None
    lock_spring: TwoPointElement | None
    unlock_actuator: TwoPointElement | None
