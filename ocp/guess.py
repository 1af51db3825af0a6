"""An initial guess without a controller: the no-slip steady turn along the path.

When the pure-pursuit baseline cannot drive the path (it leaves it, or its integration
fails), the optimiser still needs a start. :func:`kinematic_run` makes one from the
path alone: the front CG on the path at V0, its yaw rate V0 kappa(s), and the steering
of the no-slip steady turn at each curvature, as the layout declares it
(:meth:`~ocp.layouts.LayoutSpec.kinematic`: the articulation angle, or the track speed
difference and the towed unit's hitch angle). The drivetrain unknowns and every model
output are evaluated at those samples, so the result reads like a simulation
(:func:`~ocp.solver.guess_from_simulation` samples it). It is no simulation: its states
do not satisfy the equations of motion, and its metrics mean nothing.
"""

from __future__ import annotations

import math

import numpy as np

from atvsteer.dynamics.simulate import SimResult, result_from_states

__all__ = ["kinematic_run"]


def kinematic_run(problem, model, dt: float = 0.05) -> SimResult:
    """The path driven at V0 in no-slip steady turns (see the module docstring)."""
    V0, path = problem.speed, problem.path
    n = max(2, math.ceil(path.length / (V0 * dt)) + 1)
    t = np.linspace(0.0, path.length / V0, n)
    s = V0 * t
    kappa = path.curvature(s)
    states, inputs = problem.spec.kinematic(problem, t, kappa)
    X0, Y0, th = path.pose(s)
    known = {"X": X0, "Y": Y0, "theta": th, "vx": np.full(n, V0), **states}
    X = np.column_stack([known.get(name, np.zeros(n)) for name in model.state_names])
    u0 = model.default_inputs(V0, problem.vehicle)
    U = np.column_stack([inputs.get(name, np.full(n, u0[k]))
                         for k, name in enumerate(model.input_names)])
    p = model.p_value(problem.vehicle)
    Z = np.array([np.array(model.z_guess(X[k], U[k], p)).ravel() for k in range(n)])
    res = result_from_states(model, t, X, Z.reshape(n, model.nz), U, p,
                             {"message": "kinematic guess (no simulation)"}, warn=False)
    res.columns["s_path"], res.columns["e_y"] = s, np.zeros(n)
    lay = problem.spec.variables(problem, model)
    acts = problem.spec.actuator_columns(res.columns)
    for a, c in lay.actuators.items():
        res.columns[a] = acts[a]
        res.columns[f"u_{c}"] = np.gradient(acts[a], t)
    res.success = True
    return res
