"""An initial guess without a controller: the no-slip steady turn along the path.

When the pure-pursuit baseline cannot drive the path (it leaves it, or its integration
fails), the optimiser still needs a start. :func:`kinematic_run` makes one from the
path alone: the front CG on the path at V0, its yaw rate V0 kappa(s), and the steering
of the no-slip steady turn at each curvature, as the layout declares it
(:meth:`~ocp.layouts.LayoutSpec.kinematic`: the articulation angle, or the track speed
difference and the towed unit's hitch angle). The drivetrain unknowns and every model
output are evaluated at those samples, so the result reads like a simulation
(:func:`guess_from_simulation` samples it). It is no simulation: its states do not
satisfy the equations of motion, and its metrics mean nothing.

:func:`guess_from_simulation` makes the NLP's starting point from a run that drove the
path (the baseline, the kinematic run, a coarse grid's re-simulated optimum).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from atvsteer.dynamics.simulate import SimResult, result_from_states

if TYPE_CHECKING:
    from .transcription import Transcribed

__all__ = ["kinematic_run", "guess_from_simulation"]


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


def guess_from_simulation(T: Transcribed, sim: SimResult, path=None,
                          s0: float = 0.0) -> np.ndarray:
    """Scaled decision vector sampled from a simulation that drove the path.

    ``sim`` needs the columns ``s_path`` and ``e_y`` (see :func:`~ocp.baseline.run_baseline`)
    and must reach the end of the path. ``path`` and ``s0``: the path ``sim`` drove and
    the arc length on it where the transcription's node 0 sits (default: the problem's
    path, from its start; a receding horizon's window is a piece of a longer path). The
    time state starts at 0 at node 0.
    """
    m = T.model
    path = T.problem.path if path is None else path
    s_sim = np.maximum.accumulate(sim["s_path"])
    # keep samples strictly increasing in s
    keep = np.concatenate([[True], np.diff(s_sim) > 1e-9])
    s_sim = s_sim[keep]

    def col(name, s):
        return np.interp(s, s_sim, sim[name][keep])

    def states(s):
        th = path.pose(s)[2]
        e_psi = np.angle(np.exp(1j * (col("yaw_front", s) - th)))
        known = {"e_psi": e_psi, "t": np.interp(s, s_sim, sim.t[keep]) - t0}
        return np.column_stack([known[n] if n in known else col(n, s) for n in T.states])

    t0 = float(np.interp(s0, s_sim, sim.t[keep])) if s0 else 0.0
    s_nodes = T.node_s() + s0
    X = states(s_nodes)
    s_pts = T.stage_s() + s0
    U = np.column_stack([col(f"u_{c}", (s_nodes[:-1] + s_nodes[1:]) / 2)
                         for c in T.controls]) if T.controls else np.zeros((T.N, 0))
    V = np.zeros((T.N, T.npts, T.npt))
    for k in range(T.N):
        sp = s_pts[k]
        Z = np.column_stack([col(f"z_{a}", sp) for a in m.alg_names] or [np.zeros((len(sp), 0))])
        W = np.column_stack([col(w, sp) for w in m.w_names])
        V[k] = np.concatenate([states(sp), Z, W], axis=1)
    return T.pack(X, U, V)
