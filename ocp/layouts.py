"""What each vehicle layout brings to the optimal steering problem, by name.

A :class:`Layout` lists the states of the spatial problem (the path states ``e_y``,
``e_psi``, the model's body-frame states, the layout's actuator states, and the time
``t``), its controls, the bounds and scales of both, and how the model's inputs are
made from them. The transcription (:mod:`ocp.transcription`), the solver, the metrics
and the plots are written once over these names; nothing outside the model indexes a
state or an output by position.

- articulated: the model's articulation angle ``zeta`` and rate ``zeta_rate`` are
  states; the control is the commanded articulation rate ``steer_rate`` (with
  ``free_bias`` the differential biases, with ``free_speed`` the mean track speed).
- single and coupled (skid steering of the front unit): the track speed difference
  ``dv`` = V_t2 - V_t1 is an actuator state, |dv| bounded by the speed ratio bound
  ``eps_max``; the control is its rate ``dv_rate`` (m/s^2), bounded by
  ``eps_rate_max`` V0. The mean track speed stays V0: V_t1,2 = V0 -/+ dv / 2. Coupled:
  the hitch angle ``zeta`` and rate are states, |zeta| <= ``hitch_max``; the rear
  unit's drive is the vehicle's (``free``, ``differential`` at V0, or ``tracks``).
"""

from __future__ import annotations

import dataclasses

from atvsteer.dynamics.model import Model

from .problem import Problem

__all__ = ["Layout", "layout_for"]


@dataclasses.dataclass(frozen=True)
class Layout:
    """Named states and controls of one layout's spatial optimal control problem.

    Attributes
    ----------
    name : str
        The vehicle layout.
    states : tuple of str
        States of the problem in d/ds: ``e_y``, ``e_psi``, the model states listed in
        ``model_states``, the actuator states, ``t`` last.
    model_states : tuple of str
        Model states carried by the problem (the pose X, Y, theta is replaced by the
        path states).
    actuators : dict of str to str
        Actuator state -> the control that is its time derivative.
    controls : tuple of str
        Controls, piecewise constant on each interval.
    lower, upper : dict of str to float
        Bounds of states and controls (a name not listed is free).
    scale : dict of str to float
        Typical magnitude of each state and control (the NLP works in scaled variables).
    """

    name: str
    states: tuple[str, ...]
    model_states: tuple[str, ...]
    actuators: dict
    controls: tuple[str, ...]
    lower: dict
    upper: dict
    scale: dict

    def index(self, name: str) -> int:
        """Position of state ``name`` in :attr:`states`."""
        return self.states.index(name)

    def model_inputs(self, model: Model, ufix, state, control) -> list:
        """The model's inputs, ordered as ``model.input_names``.

        ``ufix`` gives the fixed inputs by position (straight running at V0, the
        vehicle's biases); ``state(name)`` and ``control(name)`` return the values of
        the problem's states and controls. Works alike on CasADi symbols and numbers.
        """
        out = []
        for k, name in enumerate(model.input_names):
            if name in self.controls:
                out.append(control(name))
            elif name == "vt_left" and "dv" in self.actuators:
                out.append(ufix[k] - state("dv") / 2)
            elif name == "vt_right" and "dv" in self.actuators:
                out.append(ufix[k] + state("dv") / 2)
            else:
                out.append(ufix[k])
        return out


def layout_for(problem: Problem, model: Model) -> Layout:
    """The :class:`Layout` of ``problem`` on ``model`` (bounds from the problem)."""
    pr, v = problem, problem.vehicle
    V0 = pr.speed
    kmax = max(float(abs(pr.path.kappa).max()), 1.0 / 50.0)
    two = v.layout != "single"
    model_states = ("vx", "vy", "r") + (("zeta", "zeta_rate") if two else ())
    lower = {"e_y": -pr.tolerance, "vx": 0.2 * V0}
    upper = {"e_y": pr.tolerance}
    scale = {"e_y": pr.tolerance, "e_psi": 0.1, "vx": V0, "vy": 0.1 * V0, "r": V0 * kmax,
             "t": pr.path.length / V0}
    if v.layout == "articulated":
        actuators = {}
        controls = pr.control_names(model.input_names)
        lower["zeta"], upper["zeta"] = -pr.zeta_max, pr.zeta_max
        scale["zeta"], scale["zeta_rate"] = pr.zeta_max, pr.rate_max
        for name in controls:
            if name == "steer_rate":
                lower[name], upper[name], scale[name] = -pr.rate_max, pr.rate_max, pr.rate_max
            elif name == "speed":
                lower[name], upper[name] = pr.speed_bounds
                scale[name] = V0
            else:  # a differential bias
                lower[name], upper[name], scale[name] = -pr.bias_max, pr.bias_max, pr.bias_max
    else:
        actuators = {"dv": "dv_rate"}
        controls = ("dv_rate",)
        lower["dv"], upper["dv"], scale["dv"] = -pr.dv_max, pr.dv_max, pr.dv_max
        r = pr.dv_rate_max
        lower["dv_rate"], upper["dv_rate"], scale["dv_rate"] = -r, r, r
        if two:
            lower["zeta"], upper["zeta"] = -pr.hitch_max, pr.hitch_max
            scale["zeta"], scale["zeta_rate"] = pr.hitch_max, V0 * kmax
    states = ("e_y", "e_psi", *model_states, *actuators, "t")
    return Layout(v.layout, states, model_states, actuators, tuple(controls), lower, upper,
                  scale)
