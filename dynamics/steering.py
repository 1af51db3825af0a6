"""How each vehicle layout is steered, declared once for simulations and steady turns.

The optimal-steering layouts (:mod:`atvsteer.ocp.layouts`) declare what an optimal
control problem needs; this module declares what a simulation, a steady sweep and a
linearisation need: the steering variable held in a steady turn (the articulation
angle zeta, or the track speed ratio eps = V_t2 / V_t1), its value at straight
running, its unit in a scenario file, the keys of the ``[steering]`` table, and the
input program they make.

- articulation (the articulated layout): zeta in deg in scenarios (rad inside), the
  program ``ramp_hold`` (``[steering] rate``, ``hold``);
- skid steering (single and coupled): eps, dimensionless, the program ``track_ramp``
  (``[steering] ratio``, ``rise_time``).
"""

from __future__ import annotations

import dataclasses
import math

from .programs import constant, ramp_hold, track_ramp
from .structure import STRUCTURES, structure_of

__all__ = ["SteeringKind", "ARTICULATION", "SKID", "STEERING", "steering_of"]


@dataclasses.dataclass(frozen=True)
class SteeringKind:
    """The steering of one kind of vehicle.

    Attributes
    ----------
    name : str
        ``articulation`` or ``skid``.
    variable : str
        The steering variable of a steady turn (``zeta`` or ``eps``).
    straight : float
        Its value at straight running (SI).
    unit : str
        Its unit in scenario files (``deg``, or empty).
    program_keys : tuple of str
        Keys of a scenario's ``[steering]`` table; the first is required.
    jointed : bool
        Whether the variable is bounded by the joint stop (joint.articulation_limit).
    gain_unit : str
        Unit of a steady gain per unit of steering input (``per rad``, ``per m/s``).
    """

    name: str
    variable: str
    straight: float
    unit: str
    program_keys: tuple[str, ...]
    jointed: bool
    gain_unit: str

    def to_si(self, value: float) -> float:
        """A scenario value (deg or dimensionless) in SI (rad or dimensionless)."""
        return math.radians(value) if self.unit == "deg" else float(value)

    def from_si(self, value: float) -> float:
        """An SI value in scenario units."""
        return math.degrees(value) if self.unit == "deg" else float(value)

    def describe(self, value: float) -> str:
        """``zeta 12 deg`` or ``eps 1.5``: a steady turn (scenario units) in words."""
        return f"{self.variable} {value:g}{' ' + self.unit if self.unit else ''}"

    def step_error(self, step: float, speeds) -> str | None:
        """Why ``step`` is no small step of the steering input at ``speeds``, or None."""
        if self.name == "articulation":
            return None if step <= 0.1 else (f"{step:g} rad/s is not a small articulation "
                                             "rate step (at most 0.1)")
        slowest = min(speeds)
        return None if step <= 0.1 * slowest else (
            f"{step:g} m/s of track speed difference is not small at {slowest:g} m/s (at "
            "most 10 % of the slowest speed)")

    def program(self, model, speed: float, table, biases: dict):
        """The input program of a ``[steering]`` table (values in scenario units)."""
        if self.name == "articulation":
            hold = self.to_si(table.hold) if table.hold is not None else None
            return ramp_hold(model, speed, math.radians(table.rate), hold, biases)
        return track_ramp(model, speed, table.ratio, table.rise_time or 0.0, biases)


    def hold_program(self, model, speed: float, value: float, biases: dict | None = None):
        """A program that reaches the steady input ``value`` (SI) and holds it.

        Articulation: the joint turned at :data:`HOLD_RATE` to ``value`` (rad) and held;
        skid: the steering ratio ``value`` reached over :data:`HOLD_RISE` s. Straight
        running (``value`` at :attr:`straight`): constant inputs. Assumed entries (the
        transient before the held input; a run on a slope starts straight).
        """
        if value == self.straight:
            return constant(model, speed)
        if self.name == "articulation":
            return ramp_hold(model, speed, math.copysign(HOLD_RATE, value), abs(value), biases)
        return track_ramp(model, speed, value, HOLD_RISE, biases)

    def hold_entry(self, value: float) -> float:
        """The time :meth:`hold_program` takes to reach the held input ``value`` (SI), s."""
        if value == self.straight:
            return 0.0
        return abs(value) / HOLD_RATE if self.name == "articulation" else HOLD_RISE


#: The articulation rate at which :meth:`SteeringKind.hold_program` turns the joint, rad/s.
HOLD_RATE = math.radians(10.0)

#: The time over which :meth:`SteeringKind.hold_program` reaches a steering ratio, s.
HOLD_RISE = 1.0

ARTICULATION = SteeringKind("articulation", "zeta", 0.0, "deg", ("rate", "hold"), True,
                            "per rad")
SKID = SteeringKind("skid", "eps", 1.0, "", ("ratio", "rise_time"), False, "per m/s")

#: The steering of each vehicle layout: by its articulation where a joint is a servo.
STEERING = {name: ARTICULATION if s.servo else SKID for name, s in STRUCTURES.items()}


def steering_of(layout: str) -> SteeringKind:
    """The :class:`SteeringKind` of vehicle layout ``layout``.

    By its articulation where a joint is a servo; read from the structure, so that a
    structure registered later has one.
    """
    return ARTICULATION if structure_of(layout).servo else SKID
