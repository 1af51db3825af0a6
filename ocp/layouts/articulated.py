"""The articulated layout: steered by the articulation joint's commanded rate.

The model's articulation angle ``zeta`` and rate ``zeta_rate`` are states, bounded by
``zeta_max``; the control is the commanded articulation rate ``steer_rate`` (bounded
by ``rate_max``), with ``free_bias`` the differential biases ``bias_<unit>`` (bounded
by ``bias_max``), with ``free_speed`` the mean track speed ``speed`` (within
``speed_bounds``). Both units drive through differentials. The steering torque of the
objective is the joint torque M.

Baseline: the pure-pursuit curvature becomes the no-slip articulation angle
(:func:`zeta_for_curvature`) and the command is the articulation rate
k_p (zeta_d - zeta), clipped to the rate and angle bounds.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from atvsteer.dynamics.model import bias_input, bias_unit

from .base import LayoutSpec, Series, Variable, pursuit_curvature

__all__ = ["Articulated", "zeta_for_curvature"]


def zeta_for_curvature(kappa: ArrayLike, l_front: float, l_rear: float) -> np.ndarray:
    """No-slip articulation angle (rad) of front-CG path curvature ``kappa`` (1/m).

    Inverts kappa = sin(zeta) / (l' + l cos(zeta)) (turning centre where the lateral
    axes through both CGs meet).
    """
    kappa = np.asarray(kappa, float)
    return np.arctan(kappa * l_front) + np.arcsin(
        np.clip(kappa * l_rear / np.sqrt(1 + (kappa * l_front) ** 2), -1, 1))


class Articulated(LayoutSpec):
    """Articulated steering (see the module docstring)."""

    name = "articulated"
    vehicle_layout = "articulated"
    options = ("zeta_max", "rate_max", "free_bias", "bias_max", "free_speed", "speed_bounds")
    reach_option = "zeta_max"
    description = "articulation-rate steering, differentials in both units"
    controls_label = "controls"
    steering_panel = "articulation angle zeta (deg)"

    def check(self, problem) -> None:
        """Both units must drive through differentials."""
        super().check(problem)
        v = problem.vehicle
        for u in v.units:
            if v.unit(u).drive != "differential":
                raise ValueError(f"{u}.drive must be 'differential' for optimal steering "
                                 "of the articulated layout")

    def control_names(self, problem, input_names) -> tuple[str, ...]:
        """The model inputs that are controls: the rate, freed biases, the freed speed."""
        out = []
        for name in input_names:
            if name == "steer_rate":
                out.append(name)
            elif bias_unit(name) and problem.free_bias:
                out.append(name)
            elif name == "speed" and problem.free_speed:
                out.append(name)
        return tuple(out)

    def variables(self, problem, model):
        """Path and body states, zeta and its rate; the rate, biases and speed as controls."""
        pr = problem
        var = self.common_variables(pr, model)
        var["zeta"] = Variable("zeta", "rad", -pr.zeta_max, pr.zeta_max, pr.zeta_max,
                               "articulation angle")
        var["zeta_rate"] = Variable("zeta_rate", "rad/s", scale=pr.rate_max,
                                    description="articulation rate")
        controls = self.control_names(pr, model.input_names)
        for name in controls:
            if name == "steer_rate":
                var[name] = Variable(name, "rad/s", -pr.rate_max, pr.rate_max, pr.rate_max,
                                     "commanded articulation rate")
            elif name == "speed":
                lo, hi = pr.speed_bounds
                var[name] = Variable(name, "m/s", lo, hi, pr.speed, "mean track speed")
            else:
                var[name] = Variable(name, "-", -pr.bias_max, pr.bias_max, pr.bias_max,
                                     f"differential bias of the {bias_unit(name)} unit")
        return self.assemble(pr, model, ("vx", "vy", "r", "zeta", "zeta_rate"), {}, controls,
                             "steer_rate", var)

    steering_torque_name = "the joint torque M"

    def steering_torque(self, get, par):
        """The joint torque M of the steering actuator, N m."""
        return get("joint_torque")

    def fixed_metrics(self, problem) -> dict:
        """With fixed biases each differential sets F2 - F1 = b G of its unit."""
        if problem.free_bias:
            return {}
        v = problem.vehicle
        b = ", ".join(f"{u} {v.unit(u).bias:g}" for u in v.units)
        return {"peak_dF_FG": f"the differentials fix F2 - F1 = b G of each unit "
                              f"(b: {b}) for the articulated layout"}

    def min_turn_radius(self, problem) -> float:
        """R = (l' + l cos zeta) / sin zeta at the largest usable angle (zeta_reach)."""
        j = problem.vehicle.joint
        z = problem.zeta_reach
        return (j.joint_to_rear + j.front_to_joint * math.cos(z)) / math.sin(z)

    def reach_text(self, problem) -> str:
        """Articulation up to the usable angle."""
        return f"articulation up to {math.degrees(problem.zeta_reach):.3g} deg"

    def steady_sweep(self, problem, steps: int):
        """Articulation angles from straight running to the usable angle."""
        values = np.linspace(0.0, problem.zeta_reach, steps + 1)[1:]
        return values, f"articulation up to {math.degrees(problem.zeta_reach):.3g} deg"

    def baseline_policy(self, problem, model, controller, lookahead, substeps):
        """Pure pursuit to the no-slip articulation angle, a rate command towards it."""
        pr, path = problem, problem.path
        lf, lr = self.pursuit_lengths(pr.vehicle)
        ufix = model.default_inputs(pr.speed, pr.vehicle)
        i_rate = model.input_names.index("steer_rate")

        def policy(obs):
            kappa = pursuit_curvature(obs, path, lookahead)
            u = ufix.copy()
            zeta_d = float(zeta_for_curvature(kappa, lf, lr))
            zeta_d = float(np.clip(zeta_d, -pr.zeta_max, pr.zeta_max))
            u[i_rate] = float(np.clip(controller.gain * (zeta_d - obs.state["zeta"]),
                                      -pr.rate_max, pr.rate_max))
            return u, u

        return policy, None

    def kinematic(self, problem, t, kappa):
        """The no-slip articulation angle of each curvature, its rate as the command."""
        lf, lr = self.pursuit_lengths(problem.vehicle)
        zeta = np.clip(zeta_for_curvature(kappa, lf, lr), -problem.zeta_max, problem.zeta_max)
        rate = np.gradient(zeta, t) if len(t) > 1 else 0 * zeta
        return ({"r": problem.speed * kappa, "zeta": zeta, "zeta_rate": rate},
                {"steer_rate": np.clip(rate, -problem.rate_max, problem.rate_max)})

    def control_series(self):
        """The commanded articulation rate (deg/s); freed biases (%)."""
        return [Series("u_steer_rate", lambda c: np.rad2deg(c["u_steer_rate"]),
                       "commanded articulation rate (deg/s)"),
                *(Series(f"u_{b}", lambda c, b=b: 100 * c[f"u_{b}"], f"{b} (%)")
                  for b in map(bias_input, ("front", "rear")))]

    def steering_series(self):
        """The articulation angle, deg."""
        return Series("zeta", lambda c: np.rad2deg(c["zeta"]), "articulation angle (deg)", "zeta")
