"""The options record of each kind of layout (issue 34): what its ``[ocp]`` keys set.

A layout declares the record it takes (:attr:`LayoutSpec.options`); a
:class:`~atvsteer.ocp.problem.Problem` holds one record of that type
(``Problem.options``), made with the defaults written here (once) where none is given.
A record of another layout's kind is refused, so an option can never be set where it
does nothing. Angles in rad, rates in rad/s.
"""

from __future__ import annotations

import dataclasses
import math

__all__ = ["NoOptions", "ArticulationOptions", "SkidOptions", "CoupledOptions", "RECORDS",
           "LAYOUT_OPTIONS", "option_names"]


@dataclasses.dataclass(frozen=True)
class NoOptions:
    """The record of a layout without options of its own."""


@dataclasses.dataclass(frozen=True)
class ArticulationOptions:
    """Steering by the commanded rate of every servo joint (``articulated``, ``train``).

    Attributes
    ----------
    zeta_max : float
        Every joint's angle bound, rad, unless ``joint_bounds`` gives it its own.
    rate_max : float
        Every servo joint's commanded rate bound, rad/s, likewise.
    joint_bounds : dict
        Joint name (``joint``, ``joint2``, ...) -> its own bounds: ``zeta_max`` (rad) and,
        for a servo joint, ``rate_max`` (rad/s) (:meth:`angle_max`, :meth:`rate_bound`;
        the layout checks the names and kinds against the vehicle's structure).
    free_bias : bool
        Whether the differential biases are controls (else fixed at the units' bias).
    bias_max : float
        Bound of |b| when the biases are free.
    free_speed : bool
        Whether the mean track speed is a control (else fixed at the problem's speed).
    speed_bounds : tuple of float
        Bounds of the mean track speed when free, m/s.
    """

    zeta_max: float = math.radians(45.0)
    rate_max: float = math.radians(10.0)
    joint_bounds: dict = dataclasses.field(default_factory=dict)
    free_bias: bool = False
    bias_max: float = 0.2
    free_speed: bool = False
    speed_bounds: tuple[float, float] = (0.0, math.inf)

    def __post_init__(self):
        if not (self.zeta_max > 0 and self.rate_max > 0):
            raise ValueError("zeta_max and rate_max must be > 0")
        for name, bounds in self.joint_bounds.items():
            for key, val in bounds.items():
                if key not in ("zeta_max", "rate_max"):
                    raise ValueError(f"joint_bounds.{name}.{key}: allowed are zeta_max, "
                                     "rate_max")
                if not (isinstance(val, (int, float)) and 0 < val <= math.pi / 2):
                    raise ValueError(f"joint_bounds.{name}.{key} = {val!r} must lie in "
                                     "(0, pi/2]")

    def angle_max(self, joint: str) -> float:
        """The angle bound of a joint, rad (its own, else ``zeta_max``).

        Parameters
        ----------
        joint : str
            The joint's name (``joint``, ``joint2``, ...).
        """
        return self.joint_bounds.get(joint, {}).get("zeta_max", self.zeta_max)

    def rate_bound(self, joint: str) -> float:
        """The commanded rate bound of a servo joint, rad/s (its own, else ``rate_max``).

        Parameters
        ----------
        joint : str
            The joint's name (``joint``, ``joint2``, ...).
        """
        return self.joint_bounds.get(joint, {}).get("rate_max", self.rate_max)


@dataclasses.dataclass(frozen=True)
class SkidOptions:
    """Skid steering of the front unit by its track speed difference (``single``).

    Attributes
    ----------
    eps_max : float
        Bound of the track speed ratio eps = V_t2 / V_t1 and of its inverse,
        dimensionless (> 1).
    eps_rate_max : float
        Bound of the rate of change of the speed ratio at straight running, 1/s (the
        track speed difference changes at most eps_rate_max * V0 m/s per second).
    """

    eps_max: float = 3.0
    eps_rate_max: float = 0.5

    def __post_init__(self):
        if not (self.eps_max > 1 and math.isfinite(self.eps_max)):
            raise ValueError(f"eps_max = {self.eps_max!r} must be a finite number > 1")
        if not (self.eps_rate_max > 0 and math.isfinite(self.eps_rate_max)):
            raise ValueError(f"eps_rate_max = {self.eps_rate_max!r} must be finite and > 0")

    def dv_max(self, speed: float) -> float:
        """Bound of |V_t2 - V_t1|, m/s.

        From eps_max: V_t2 / V_t1 = eps_max at V_t1,2 = V0 -/+ dv/2.

        Parameters
        ----------
        speed : float
            The mean track speed V0, m/s.
        """
        return 2 * speed * (self.eps_max - 1) / (self.eps_max + 1)

    def dv_rate_max(self, speed: float) -> float:
        """Bound of d(V_t2 - V_t1)/dt, m/s^2 (eps_rate_max V0).

        Parameters
        ----------
        speed : float
            The mean track speed V0, m/s.
        """
        return self.eps_rate_max * speed


@dataclasses.dataclass(frozen=True)
class CoupledOptions(SkidOptions):
    """Skid steering of a coupled vehicle, its hitch angle bounded (``coupled``).

    Attributes
    ----------
    hitch_max : float
        Bound of the hitch angle |zeta|, rad (jackknife).
    """

    hitch_max: float = math.radians(60.0)

    def __post_init__(self):
        super().__post_init__()
        if not 0 < self.hitch_max <= math.pi / 2:
            raise ValueError(f"hitch_max = {self.hitch_max!r} must lie in (0, pi/2] rad")


#: The records of the layouts this package declares.
RECORDS = (NoOptions, ArticulationOptions, SkidOptions, CoupledOptions)


def option_names(record: type) -> tuple[str, ...]:
    """The option names (fields) of an options record type.

    Parameters
    ----------
    record : type
        A dataclass of this module (or a layout's own record).
    """
    return tuple(f.name for f in dataclasses.fields(record))


#: Every layout option, in the order of the records (the ``[ocp]`` keys of
#: :data:`~atvsteer.scenarios.ocp_run.OPTION_KEYS` set them).
LAYOUT_OPTIONS = tuple(dict.fromkeys(n for r in RECORDS for n in option_names(r)))
