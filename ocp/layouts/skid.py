"""Skid steering of the front unit: the single vehicle and the tow-pin coupled one.

The track speed difference ``dv`` = V_t2 - V_t1 of the front unit is an actuator
state, |dv| bounded by the speed ratio bound ``eps_max``; the control is its rate
``dv_rate`` (m/s^2), bounded by ``eps_rate_max`` V0. The mean track speed stays V0:
V_t1,2 = V0 -/+ dv / 2. Coupled: the hitch angle ``zeta`` and rate are states,
|zeta| <= ``hitch_max``; the rear unit's drive is the vehicle's (``free``,
``differential`` at V0, or ``tracks``). The steering torque of the objective is the
yaw moment (F_2 - F_1) B / 2 of the front unit's tracks.

Baseline: the pure-pursuit curvature becomes a yaw rate r_d = V0 kappa and a track
speed difference dv_d = B (r_d + k_r (r_d - r)) (the no-slip value plus yaw-rate
feedback, which makes up for the track slip of skid steering); dv moves towards it at
the rate k_p (dv_d - dv), clipped to the bounds on dv and its rate, so the track
speeds ramp within each period.
"""

from __future__ import annotations

import numpy as np

from .base import LayoutSpec, Series, Variable, pursuit_curvature, typical_curvature
from .options import CoupledOptions, SkidOptions

__all__ = ["SkidSteering", "Single", "Coupled"]


class SkidSteering(LayoutSpec):
    """Skid steering of the front unit by its track speed difference (module docstring)."""

    options: type = SkidOptions
    reach_option = "eps_max"
    controls_label = "control"
    steering_panel = "track speed ratio eps = V2/V1"
    #: Model states carried besides the path states (the pose is replaced).
    model_states: tuple[str, ...] = ("vx", "vy", "r")

    def check(self, problem) -> None:
        """The front unit must be driven by its track speeds."""
        super().check(problem)
        v = problem.vehicle
        if v.front.drive != "tracks":
            raise ValueError(f"front.drive must be 'tracks' (skid steering) for optimal "
                             f"steering of the {self.name} layout")

    def skid_variables(self, problem, model) -> dict:
        """The common variables, dv and its rate."""
        pr = problem
        var = self.common_variables(pr, model)
        var["dv"] = Variable("dv", "m/s", -pr.dv_max, pr.dv_max, pr.dv_max,
                             "track speed difference V_t2 - V_t1 of the front unit")
        r = pr.dv_rate_max
        var["dv_rate"] = Variable("dv_rate", "m/s^2", -r, r, r,
                                  "rate of the track speed difference")
        return var

    def variables(self, problem, model):
        """Path and body states, dv; its rate as the control."""
        return self.assemble(problem, model, self.model_states, {"dv": "dv_rate"},
                             ("dv_rate",), "dv_rate", self.skid_variables(problem, model))

    def model_inputs(self, model, ufix, state, control, controls) -> list:
        """The front track speeds V0 -/+ dv / 2; every other input fixed."""
        out = []
        for k, name in enumerate(model.input_names):
            if name in controls:
                out.append(control(name))
            elif name == "vt_left":
                out.append(ufix[k] - state("dv") / 2)
            elif name == "vt_right":
                out.append(ufix[k] + state("dv") / 2)
            else:
                out.append(ufix[k])
        return out

    def actuator_columns(self, columns: dict) -> dict:
        """Dv = V_t2 - V_t1 from the track speed inputs of a run."""
        return {"dv": columns["u_vt_right"] - columns["u_vt_left"]}

    steering_torque_name = "the yaw moment (F2 - F1) B/2 of the front tracks"

    def steering_torque(self, get, par):
        """The yaw moment (F_2 - F_1) B / 2 of the front unit's tracks, N m."""
        return (get("F_front_right") - get("F_front_left")) * par("front.tread") / 2

    def min_turn_radius(self, problem) -> float:
        """R = V0 B / dv_max, the front unit turning at r = dv_max / B (no slip)."""
        return problem.speed * problem.vehicle.front.tread / problem.dv_max

    def reach_text(self, problem) -> str:
        """The speed ratio bound."""
        return f"track speed ratio up to {problem.options.eps_max:g}, no slip"

    def steady_sweep(self, problem, steps: int):
        """Speed ratios from straight running to eps_max."""
        values = np.linspace(1.0, problem.options.eps_max, steps + 1)[1:]
        return values, f"speed ratio up to {problem.options.eps_max:g}"

    def baseline_policy(self, problem, model, controller, lookahead, substeps):
        """Pure pursuit to a yaw rate, a ramp of dv towards the track speed difference."""
        pr, v, path = problem, problem.vehicle, problem.path
        ufix = model.default_inputs(pr.speed, v)
        names = model.input_names
        i_l, i_r = names.index("vt_left"), names.index("vt_right")
        act = {"dv": 0.0, "rates": [0.0]}  # the actuator state and its rates

        def policy(obs):
            kappa = pursuit_curvature(obs, path, lookahead)
            u = ufix.copy()
            dv = act["dv"]
            r_d = pr.speed * kappa
            dv_d = v.front.tread * (r_d + controller.yaw_gain * (r_d - obs.state["r"]))
            dv_d = float(np.clip(dv_d, -pr.dv_max, pr.dv_max))
            rate = float(np.clip(controller.gain * (dv_d - dv), -pr.dv_rate_max,
                                 pr.dv_rate_max))
            dv1 = float(np.clip(dv + rate * controller.dt, -pr.dv_max, pr.dv_max))
            rate = (dv1 - dv) / controller.dt
            u[i_l], u[i_r] = pr.speed - dv / 2, pr.speed + dv / 2
            u_end = u.copy()
            u_end[i_l], u_end[i_r] = pr.speed - dv1 / 2, pr.speed + dv1 / 2
            act["dv"] = dv1
            act["rates"] += [rate] * substeps
            return u, u_end

        def columns(res):  # the actuator state and its rate (held over the period ending
            res.columns.update(self.actuator_columns(res.columns))  # at a row)
            rates = act["rates"][:len(res.t)]
            rates[0] = rates[1] if len(rates) > 1 else 0.0
            res.columns["u_dv_rate"] = np.array(rates)

        return policy, columns

    def kinematic(self, problem, t, kappa):
        """The no-slip track speed difference B V0 kappa (within its bound)."""
        V0 = problem.speed
        dv = np.clip(problem.vehicle.front.tread * V0 * kappa, -problem.dv_max, problem.dv_max)
        return {"r": V0 * kappa}, {"vt_left": V0 - dv / 2, "vt_right": V0 + dv / 2}

    def control_series(self):
        """The rate of the track speed difference, m/s^2."""
        return [Series("u_dv_rate", lambda c: c["u_dv_rate"],
                       "rate of the track speed difference (m/s^2)")]

    def steering_series(self):
        """The track speed ratio eps = V2/V1."""
        return Series("u_vt_right", lambda c: c["u_vt_right"] / c["u_vt_left"],
                      "track speed ratio eps = V2/V1", "eps")


class Single(SkidSteering):
    """The single tracked vehicle, skid-steered."""

    name = "single"
    vehicle_layout = "single"
    description = "skid steering of a single unit"

    def pursuit_lengths(self, vehicle):
        """Half the contact length each way."""
        return vehicle.front.contact_length / 2, vehicle.front.contact_length / 2


class Coupled(SkidSteering):
    """Two units coupled by a tow pin, the front unit skid-steered."""

    name = "coupled"
    vehicle_layout = "coupled"
    options = CoupledOptions
    description = "skid steering of the front unit, the rear towed at a pin"
    model_states = ("vx", "vy", "r", "zeta", "zeta_rate")

    def variables(self, problem, model):
        """The skid variables and the hitch angle, bounded by hitch_max."""
        pr = problem
        var = self.skid_variables(pr, model)
        hmax = pr.options.hitch_max
        var["zeta"] = Variable("zeta", "rad", -hmax, hmax, hmax, "hitch angle")
        var["zeta_rate"] = Variable("zeta_rate", "rad/s", scale=pr.speed * typical_curvature(pr),
                                    description="hitch angle rate")
        return self.assemble(pr, model, self.model_states, {"dv": "dv_rate"}, ("dv_rate",),
                             "dv_rate", var)

    def kinematic(self, problem, t, kappa):
        """Skid steering's, and the towed unit's no-slip hitch angle (within hitch_max)."""
        from .articulated import zeta_for_curvature

        states, inputs = super().kinematic(problem, t, kappa)
        lf, lr = self.pursuit_lengths(problem.vehicle)
        zeta = np.clip(zeta_for_curvature(kappa, lf, lr), -problem.options.hitch_max,
                       problem.options.hitch_max)
        states.update(zeta=zeta, zeta_rate=np.gradient(zeta, t) if len(t) > 1 else 0 * zeta)
        return states, inputs
