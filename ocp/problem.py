"""The optimal steering problem: path, objective, bounds, start; no transcription.

The problem is stated in the path's arc length s (a spatial reformulation): the
independent variable runs from 0 to the path length, so the run ends at the end of
the path by construction and the final time t(s_end) is free (a state of the
problem). The front CG's pose is written in the path's Frenet frame: lateral offset
e_y (m, left +) and heading error e_psi (rad); the corridor is then the simple bound
|e_y| <= tolerance. This needs d s/dt > 0 (the vehicle drives forward along the path)
and |e_y| < 1/|kappa|, both true in a narrow corridor.
"""

from __future__ import annotations

import dataclasses
import math

from dynamics.params import Vehicle

from .path import Path

__all__ = ["Problem", "OBJECTIVES"]

#: Objective terms (each an integral over the run) and their units.
OBJECTIVES = {
    "slip": "slip energy, integral of the slip power, J",
    "torque": "integral of sum_j (F_j / G)^2 over the tracks, s",
    "steering": "integral of the steering torque squared, N^2 m^2 s",
    "time": "final time, s",
}


@dataclasses.dataclass(frozen=True)
class Problem:
    """A path-following optimal control problem of one vehicle.

    Attributes
    ----------
    vehicle : Vehicle
        Layout and parameters (articulated: controls are the commanded articulation
        rate and, if freed, the differential biases and the mean track speed).
    path : Path
        Reference path of the front CG.
    speed : float
        V0, mean track speed and initial forward speed, m/s.
    objective : dict
        Term name (see :data:`OBJECTIVES`) -> weight; e.g. ``{"slip": 1.0}``. Each term
        is divided by its value on the initial guess, so weights compare like terms.
    regularization : float
        Weight of the control-rate penalty, dimensionless (integral over s of
        (du/ds / u_range)^2 times the path length).
    tolerance : float
        Corridor half-width for the front CG, m.
    zeta_max : float
        Articulation angle bound, rad.
    rate_max : float
        Commanded articulation rate bound, rad/s.
    free_bias : bool
        Whether the differential biases are controls (else fixed at the units' bias).
    bias_max : float
        Bound of |b| when the biases are free.
    free_speed : bool
        Whether the mean track speed is a control (else fixed at ``speed``).
    speed_bounds : tuple of float
        Bounds of the mean track speed when free, m/s.
    """

    vehicle: Vehicle
    path: Path
    speed: float
    objective: dict = dataclasses.field(default_factory=lambda: {"slip": 1.0})
    regularization: float = 1e-3
    tolerance: float = 0.1
    zeta_max: float = math.radians(45.0)
    rate_max: float = math.radians(10.0)
    free_bias: bool = False
    bias_max: float = 0.2
    free_speed: bool = False
    speed_bounds: tuple[float, float] = (0.0, math.inf)

    def __post_init__(self):
        if self.vehicle.layout != "articulated":
            raise ValueError("optimal steering is implemented for the articulated layout "
                             f"(got {self.vehicle.layout!r})")
        for u in self.vehicle.units:
            if self.vehicle.unit(u).drive != "differential":
                raise ValueError(f"{u}.drive must be 'differential' for optimal steering")
        unknown = set(self.objective) - set(OBJECTIVES)
        if unknown:
            raise ValueError(f"objective {sorted(unknown)}: allowed are {', '.join(OBJECTIVES)}")
        if not self.objective or any(w < 0 for w in self.objective.values()):
            raise ValueError("objective weights must be >= 0, at least one term")
        if not (self.tolerance > 0 and self.zeta_max > 0 and self.rate_max > 0
                and self.speed > 0):
            raise ValueError("tolerance, zeta_max, rate_max and speed must be > 0")
        lo, hi = self.speed_bounds
        if self.free_speed and not (0 < lo <= self.speed <= hi < math.inf):
            raise ValueError("free_speed needs finite speed_bounds (min, max) with "
                             "0 < min <= speed <= max")

    @property
    def objective_name(self) -> str:
        """Name of the objective: the term, or a weighted sum such as slip+0.5*torque."""
        terms = [k if w == 1 else f"{w:g}*{k}" for k, w in self.objective.items() if w > 0]
        return "+".join(terms)

    def control_names(self, input_names) -> tuple[str, ...]:
        """The model inputs that are controls of this problem."""
        out = []
        for name in input_names:
            if name == "steer_rate":
                out.append(name)
            elif name.startswith("bias_") and self.free_bias:
                out.append(name)
            elif name == "speed" and self.free_speed:
                out.append(name)
        return tuple(out)
