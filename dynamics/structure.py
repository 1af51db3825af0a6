"""A vehicle's structure, declared once: its units, the joints between them, their drives.

A vehicle of ``docs/model.md`` is an ordered chain of tracked units and the joints
between neighbours. Each joint is

- ``servo``: a steered articulation joint, its angle zeta driven by a rate servo (the
  articulated layout: the vehicle steers by the joint);
- ``free``: a tow pin, its hitch angle a state of the motion (the coupled layout: the
  vehicle steers by its tracks).

Each unit has a default drive (``differential``, skid-steered ``tracks`` or ``free``:
towed, docs/model.md section 6). The named layouts are registered structures
(:data:`STRUCTURES`); the rest of the library asks a structure what it is made of (how
many units, whether a joint is a servo or free) instead of comparing the layout's
name, and the tables keyed by layout that remain (:data:`~dynamics.params.UNITS`,
:data:`~dynamics.params.DEFAULT_DRIVE`) are read from here.

Scope (issue 34, first part): the chain of today's model, one or two units and at most
one joint; the equations for longer chains are still to be written.
"""

from __future__ import annotations

import dataclasses
from typing import Literal

__all__ = ["JointSpec", "Structure", "STRUCTURES", "JOINT_KINDS", "DRIVES", "SERVO_KEYS",
           "structure_of"]

#: The kinds of joint between neighbouring units.
JOINT_KINDS: tuple[str, ...] = ("servo", "free")

#: The ``[joint]`` keys only a servo joint reads (a free tow pin has no servo): key ->
#: what it is.
SERVO_KEYS: dict[str, str] = {"servo_time_constant": "the time constant of a steering servo"}

#: The drives of a unit (docs/model.md section 6).
DRIVES: tuple[str, ...] = ("differential", "tracks", "free")


@dataclasses.dataclass(frozen=True)
class JointSpec:
    """A joint between two neighbouring units of the chain.

    Attributes
    ----------
    kind : {"servo", "free"}
        A steered articulation joint (its rate servo) or a tow pin (a free hitch angle).
    ahead : str
        The unit in front of the joint.
    behind : str
        The unit behind it.
    """

    kind: Literal["servo", "free"]
    ahead: str
    behind: str

    def __post_init__(self):
        if self.kind not in JOINT_KINDS:
            raise ValueError(f"joint kind = {self.kind!r}: allowed are "
                             f"{', '.join(JOINT_KINDS)}")


@dataclasses.dataclass(frozen=True)
class Structure:
    """The units of a vehicle, front to rear, the joints between them and the drives.

    Attributes
    ----------
    name : str
        The registered name (the layout of a scenario file).
    units : tuple of str
        The units, front to rear.
    joints : tuple of JointSpec
        One per pair of neighbours, front to rear.
    drives : tuple of str
        The default drive of each unit (as ``units``).
    """

    name: str
    units: tuple[str, ...]
    joints: tuple[JointSpec, ...]
    drives: tuple[str, ...]

    def __post_init__(self):
        if not self.units:
            raise ValueError(f"structure {self.name!r}: no unit")
        if len(set(self.units)) != len(self.units):
            raise ValueError(f"structure {self.name!r}: a unit named twice in {self.units}")
        if len(self.joints) != len(self.units) - 1:
            raise ValueError(f"structure {self.name!r}: {len(self.units)} units need "
                             f"{len(self.units) - 1} joints, not {len(self.joints)}")
        for k, j in enumerate(self.joints):
            if (j.ahead, j.behind) != self.units[k:k + 2]:
                raise ValueError(f"structure {self.name!r}: joint {k} joins {j.ahead!r} and "
                                 f"{j.behind!r}, not the neighbours {self.units[k:k + 2]}")
        if len(self.drives) != len(self.units):
            raise ValueError(f"structure {self.name!r}: one drive per unit")
        for d in self.drives:
            if d not in DRIVES:
                raise ValueError(f"structure {self.name!r}: drive = {d!r}: allowed are "
                                 f"{', '.join(DRIVES)}")

    @property
    def servo(self) -> bool:
        """Whether a joint is a servo: the vehicle steers by its articulation."""
        return any(j.kind == "servo" for j in self.joints)

    @property
    def free(self) -> bool:
        """Whether a joint is free: a hitch angle is a state of the motion."""
        return any(j.kind == "free" for j in self.joints)

    @property
    def jointed(self) -> bool:
        """Whether the vehicle has more than one unit (a joint, its parameters)."""
        return bool(self.joints)

    @property
    def default_drive(self) -> dict[str, str]:
        """Unit -> its default drive."""
        return dict(zip(self.units, self.drives, strict=True))


#: The registered structures (the layouts of scenario files).
STRUCTURES: dict[str, Structure] = {
    s.name: s for s in (
        Structure("articulated", ("front", "rear"), (JointSpec("servo", "front", "rear"),),
                  ("differential", "differential")),
        Structure("coupled", ("front", "rear"), (JointSpec("free", "front", "rear"),),
                  ("tracks", "free")),
        Structure("single", ("front",), (), ("tracks",)),
    )
}


def structure_of(layout: str) -> Structure:
    """The registered :class:`Structure` of a layout name (ValueError naming the allowed)."""
    try:
        return STRUCTURES[layout]
    except KeyError:
        raise ValueError(f"layout = {layout!r}: allowed are {', '.join(STRUCTURES)}") from None
