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

A chain may have any number of units up to :data:`MAX_UNITS` (docs/model.md section 5a
states the equations for N units). Each joint names its parameter section (``joint``,
``joint2``, ...), its angle state (``zeta``, ``zeta2``, ...; the rate is
``<angle>_rate``) and, for a servo, its commanded-rate input (``steer_rate``,
``steer_rate2``, ...): the two-unit structures keep today's names, so their models are
today's. A new structure is data: declare it and :func:`register` it.
"""

from __future__ import annotations

import dataclasses
from typing import Literal

__all__ = ["JointSpec", "Structure", "STRUCTURES", "JOINT_KINDS", "DRIVES", "SERVO_KEYS",
           "MAX_UNITS", "structure_of", "register", "chain"]

#: The longest chain the model is built for (a bound on the symbolic system's size: its
#: linear system has 3 N unknowns).
MAX_UNITS = 6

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
    name : str
        Its parameter section (``joint``: the keys of :class:`~dynamics.params.JointParams`
        are ``joint.front_to_joint``, ...); also the prefix of its outputs
        (``joint_fx``, ``joint_torque``).
    angle : str
        The state of its angle (``zeta``: the unit ahead's yaw less the unit behind's);
        its rate is ``<angle>_rate``.
    steer : str
        A servo joint's commanded-rate input (``steer_rate``), rad/s.
    """

    kind: Literal["servo", "free"]
    ahead: str
    behind: str
    name: str = "joint"
    angle: str = "zeta"
    steer: str = "steer_rate"

    def __post_init__(self):
        if self.kind not in JOINT_KINDS:
            raise ValueError(f"joint kind = {self.kind!r}: allowed are "
                             f"{', '.join(JOINT_KINDS)}")
        for key in ("name", "angle", "steer"):
            if not str(getattr(self, key)).isidentifier():
                raise ValueError(f"joint {key} = {getattr(self, key)!r}: a name (letters, "
                                 "digits, underscores)")

    @property
    def rate(self) -> str:
        """The state of the joint's angular rate."""
        return f"{self.angle}_rate"

    @property
    def acc(self) -> str:
        """The output (and, for a free joint, the unknown) of its angular acceleration."""
        return f"{self.angle}_acc"

    @property
    def servo(self) -> bool:
        """Whether the joint is steered by a rate servo."""
        return self.kind == "servo"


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
    paper : bool
        One of the layouts Watanabe & Kitano (1986) compare (``articulated``,
        ``coupled``, ``single``): the rows of the paper's comparisons
        (:data:`~atvsteer.ocp.compare.VARIANTS`).
    """

    name: str
    units: tuple[str, ...]
    joints: tuple[JointSpec, ...]
    drives: tuple[str, ...]
    paper: bool = False

    def __post_init__(self):
        if not self.units:
            raise ValueError(f"structure {self.name!r}: no unit")
        if len(self.units) > MAX_UNITS:
            raise ValueError(f"structure {self.name!r}: {len(self.units)} units; the model "
                             f"covers chains of at most {MAX_UNITS} units")
        if len(set(self.units)) != len(self.units):
            raise ValueError(f"structure {self.name!r}: a unit named twice in {self.units}")
        if len(self.joints) != len(self.units) - 1:
            raise ValueError(f"structure {self.name!r}: {len(self.units)} units need "
                             f"{len(self.units) - 1} joints, not {len(self.joints)}")
        for k, j in enumerate(self.joints):
            if (j.ahead, j.behind) != self.units[k:k + 2]:
                raise ValueError(f"structure {self.name!r}: joint {k} joins {j.ahead!r} and "
                                 f"{j.behind!r}, not the neighbours {self.units[k:k + 2]}")
        for key in ("name", "angle", "steer"):
            seen = [getattr(j, key) for j in self.joints if key != "steer" or j.servo]
            if len(set(seen)) != len(seen):
                raise ValueError(f"structure {self.name!r}: a joint {key} used twice in {seen}")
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

    @property
    def servo_joints(self) -> tuple[JointSpec, ...]:
        """The servo joints, front to rear."""
        return tuple(j for j in self.joints if j.servo)

    @property
    def free_joints(self) -> tuple[JointSpec, ...]:
        """The free joints (tow pins), front to rear."""
        return tuple(j for j in self.joints if not j.servo)

    @property
    def states(self) -> tuple[str, ...]:
        """The model's states (docs/model.md section 5a).

        The front unit's pose and velocities, then each joint's angle and rate.
        """
        out: tuple[str, ...] = ("X", "Y", "theta", "vx", "vy", "r")
        for j in self.joints:
            out += (j.angle, j.rate)
        return out

    def joint(self, name: str) -> JointSpec:
        """The joint whose parameter section is ``name``."""
        for j in self.joints:
            if j.name == name:
                return j
        raise ValueError(f"structure {self.name!r} has no joint {name!r} (it has "
                         f"{', '.join(j.name for j in self.joints) or 'none'})")


def chain(name: str, kinds: tuple[str, ...], drives: tuple[str, ...]) -> Structure:
    """A chain of ``len(kinds) + 1`` units joined by joints of ``kinds``, front to rear.

    The names follow the two-unit structures': units ``front``, ``middle`` (three units)
    or ``unit2``, ``unit3``, ... (more), ``rear``; joint k (from 1) is ``joint`` /
    ``zeta`` / ``steer_rate`` for k = 1 and ``joint<k>`` / ``zeta<k>`` /
    ``steer_rate<k>`` after it.

    Parameters
    ----------
    name : str
        The structure's name.
    kinds : tuple of str
        Each joint's kind, front to rear.
    drives : tuple of str
        Each unit's default drive, front to rear.
    """
    n = len(kinds) + 1
    if n == 1:
        units: tuple[str, ...] = ("front",)
    elif n == 3:
        units = ("front", "middle", "rear")
    else:
        units = ("front",) + tuple(f"unit{k}" for k in range(2, n)) + ("rear",)
    joints = tuple(JointSpec(kind, units[k], units[k + 1],  # type: ignore[arg-type]
                             *(("joint", "zeta", "steer_rate") if k == 0 else
                               (f"joint{k + 1}", f"zeta{k + 1}", f"steer_rate{k + 1}")))
                   for k, kind in enumerate(kinds))
    return Structure(name, units, joints, tuple(drives))


#: The registered structures (the layouts of scenario files).
STRUCTURES: dict[str, Structure] = {
    s.name: s for s in (
        Structure("articulated", ("front", "rear"), (JointSpec("servo", "front", "rear"),),
                  ("differential", "differential"), paper=True),
        Structure("coupled", ("front", "rear"), (JointSpec("free", "front", "rear"),),
                  ("tracks", "free"), paper=True),
        Structure("single", ("front",), (), ("tracks",), paper=True),
        # issue 34: a train of three tracked units steered at both joints (a multi-section
        # articulated carrier), every unit through a differential, locked to one speed
        chain("train", ("servo", "servo"), ("differential",) * 3),
    )
}


def register(structure: Structure) -> Structure:
    """Register ``structure`` under its name (a vehicle ``layout``); returns it.

    A structure registered twice with another definition is refused.
    """
    old = STRUCTURES.get(structure.name)
    if old is not None and old != structure:
        raise ValueError(f"structure {structure.name!r} is registered already, "
                         "with another definition")
    STRUCTURES[structure.name] = structure
    return structure


def structure_of(layout: str) -> Structure:
    """The registered :class:`Structure` of a layout name (ValueError naming the allowed)."""
    try:
        return STRUCTURES[layout]
    except KeyError:
        raise ValueError(f"layout = {layout!r}: allowed are {', '.join(STRUCTURES)}") from None
