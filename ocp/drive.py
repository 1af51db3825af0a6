"""A feedback controller driving a path: the sampled-data loop, written once.

Every ``dt`` seconds the front CG is projected on the path (arc length s, lateral
offset e_y, heading error e_psi) and a *policy* returns the model inputs at the start
and at the end of the period (equal for a zero-order hold; a ramp where an actuator
state such as the track speed difference moves at a constant rate within the period).
The vehicle is integrated by IDAS over each period. The run ends when the front CG
reaches the end of the path, or after four times the nominal driving time.

The pure-pursuit baseline (:mod:`ocp.baseline`) and the LQR tracking controller
(:mod:`closedloop.tracking`) are policies of this loop.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np

from atvsteer.dynamics.interrupt import check
from atvsteer.dynamics.mobility import mark_immobile
from atvsteer.dynamics.model import Model
from atvsteer.dynamics.simulate import SimResult, ZohStepper, result_from_states
from atvsteer.dynamics.stability import mark_slope

from .problem import Problem, integrand_function

if TYPE_CHECKING:
    from .disturbance import Plant

__all__ = ["drive", "Observation", "Actuated"]


class Observation:
    """What a policy sees at the start of a control period.

    Attributes
    ----------
    t : float
        Time, s.
    x : ndarray
        Model state (pose in the ground frame).
    s, e_y, e_psi : float
        The front CG's arc length on the path (m), lateral offset (m, left +) and
        heading error (rad).
    state : dict
        The model state by name.
    outputs : ndarray
        The model outputs :func:`drive` was asked to measure (its ``outputs``, in that
        order, through the plant's noise), at the inputs the vehicle has now; empty if
        none were asked for.
    """

    __slots__ = ("t", "x", "s", "e_y", "e_psi", "state", "outputs")

    def __init__(self, t: float, x: np.ndarray, s: float, e_y: float, e_psi: float,
                 names: Sequence[str], outputs: np.ndarray | None = None):
        self.t, self.x, self.s, self.e_y, self.e_psi = t, x, s, e_y, e_psi
        self.state = dict(zip(names, x, strict=True))
        self.outputs = np.zeros(0) if outputs is None else outputs


def drive(problem: Problem, model: Model,
          policy: Callable[[Observation], tuple[np.ndarray, np.ndarray]], dt: float,
          p: np.ndarray | None = None, substeps: int = 1, x0: np.ndarray | None = None,
          stats: dict | None = None, columns: Callable[[SimResult], object] | None = None,
          plant: Plant | None = None, outputs: Sequence[str] = ()) -> SimResult:
    """Drive ``problem.path`` with ``policy``; return the run with path columns.

    Parameters
    ----------
    problem : Problem
        Path, speed and vehicle (its parameters unless ``p`` is given).
    model : Model
        Of the problem's vehicle structure.
    policy : callable
        ``policy(obs) -> (u, u_end)``: model inputs at the start and the end of the
        period (:class:`Observation`).
    dt : float
        Control period, s.
    p : ndarray, optional
        Parameter vector (default: the problem's vehicle).
    substeps : int
        Output points per control period.
    x0 : ndarray, optional
        Start state (default: at the path's start pose, vx = V0, everything else 0).
    stats : dict, optional
        Added to the result's statistics.
    columns : callable, optional
        ``columns(result)`` adds policy columns to the result (e.g. actuator states).
    plant : Plant, optional
        A disturbance bound to the vehicle driven (:meth:`ocp.disturbance.Disturbance.plant`):
        its terrain patches set the parameters of each period (``p`` is then unused),
        its speed factor scales the track speeds the vehicle receives, and the policy
        sees the state through its measurement noise. The run's input columns are the
        inputs the vehicle received.
    outputs : sequence of str
        Model outputs the policy measures (:attr:`Observation.outputs`): e.g. each
        sprocket's speed and force for an estimator (:mod:`closedloop.estimation`),
        evaluated at the state and the inputs the vehicle has at the sample, through the
        plant's noise on them (:meth:`ocp.disturbance.Plant.measure_outputs`).

    Returns
    -------
    SimResult
        With ``s_path`` and ``e_y`` (the projection of the front CG on the path);
        ``success`` if the end of the path was reached.
    """
    pr, path = problem, problem.path
    p = model.p_value(pr.vehicle) if p is None else np.asarray(p, float)
    if plant is not None:
        p = plant.p_at(0.0)
    ix = {n: k for k, n in enumerate(model.state_names)}
    if x0 is None:
        x = np.zeros(model.nx)
        X0, Y0, th0 = path.pose(0.0)
        x[ix["X"]], x[ix["Y"]], x[ix["theta"]], x[ix["vx"]] = X0, Y0, th0, pr.speed
    else:
        x = np.asarray(x0, float).copy()
    # the objective terms integrated with the states (run_metrics reads them)
    qnames, qfun = integrand_function(pr, model)
    stepper = ZohStepper(model, "idas", substeps, rtol=1e-8, atol=1e-9, quadrature=qfun)
    total = np.zeros(len(qnames))
    t, s_now = 0.0, 0.0
    t_max = 4.0 * path.length / pr.speed
    message = "ok"
    # before the run: straight running at V0 (the row at t = 0 shows these inputs)
    u0 = model.default_inputs(pr.speed, pr.vehicle)
    z = np.array(model.solve_z(model.z_guess(x, u0, p), x, u0, p)).ravel()
    ts, xs, zs, us, ps = [0.0], [x], [z], [u0], [p]
    i_out = [model.index(n) for n in outputs]
    while True:
        s_arr, e_arr = path.to_frenet(x[ix["X"]], x[ix["Y"]], s_hint=s_now)
        s_now = float(s_arr[0])
        if s_now >= path.length - 1e-9 or t >= t_max:
            break
        heading = float(path.pose(s_now)[2])
        e_psi = float(np.angle(np.exp(1j * (x[ix["theta"]] - heading))))
        e_y = float(e_arr[0])
        xm = x
        if plant is not None:
            p = plant.p_at(s_now)
            xm, e_y, e_psi = plant.measure(x, e_y, e_psi, heading)
        ym = None
        if i_out:
            ym = np.array(model.dae(x, z, us[-1], p)[2]).ravel()[i_out]
            if plant is not None:
                ym = plant.measure_outputs(outputs, ym)
        u, u_end = policy(Observation(t, xm, s_now, e_y, e_psi, model.state_names, ym))
        u, u_end = np.asarray(u, float), np.asarray(u_end, float)
        if plant is not None:
            u, u_end = plant.inputs(s_now, u), plant.inputs(s_now, u_end)
        try:
            X, Z = stepper.step(x, z, u, dt, p, u_end)
        except RuntimeError as err:
            check()
            message = f"integration failed at t = {t:.3g} s ({err!s:.60})"
            break
        total += np.asarray(stepper.last_quadrature)
        frac = np.arange(1, substeps + 1) / substeps
        ts += list(t + dt * frac)
        xs += list(X)
        zs += list(Z)
        us += list(u + frac[:, None] * (u_end - u))
        ps += [p] * substeps
        x, z, t = X[-1], Z[-1], t + dt
    res = result_from_states(model, ts, xs, zs, us, np.array(ps) if plant else p,
                             {"message": message, **(stats or {})}, warn=False)
    res.integrals = {n: float(v) for n, v in zip(qnames, total, strict=True)}
    s_all, e_all = path.to_frenet(res["x_front"], res["y_front"],
                                  s_hint=np.linspace(0, s_now, len(res.t)))
    res.columns["s_path"] = s_all
    res.columns["e_y"] = e_all
    if columns is not None:
        columns(res)
    res.success = message == "ok" and s_now >= path.length - 1e-9
    if not res.success and message == "ok":
        res.stats["message"] = f"did not reach the end of the path in {t_max:.3g} s"
    return mark_slope(model, mark_immobile(model, res))


def wrap(a: float) -> float:
    """Angle ``a`` (rad) wrapped to [-pi, pi)."""
    return (a + math.pi) % (2 * math.pi) - math.pi


class Actuated:
    """A layout's controls applied over one control period, for a policy of :func:`drive`.

    The layout's actuator states (e.g. the track speed difference) are integrated over
    the period at their control's rate, within their bounds (the rate is cut where a
    bound stops it); :meth:`apply` returns the model inputs at the start and the end of
    the period and records the controls applied, which :meth:`columns` writes into the
    run (with the layout's actuator columns). Shared by the LQR and the MPC.

    Attributes
    ----------
    acts : dict
        The actuator states now (0 at the start).
    """

    def __init__(self, layout, model: Model, ufix, dt: float, substeps: int = 1):
        self.lay, self.model, self.ufix, self.dt, self.substeps = (layout, model, ufix, dt,
                                                                  substeps)
        self.acts = {a: 0.0 for a in layout.actuators}
        self.ic = {a: layout.controls.index(c) for a, c in layout.actuators.items()}
        self.applied = [np.zeros(len(layout.controls))]

    def apply(self, state: dict, u: np.ndarray):
        """(u_start, u_end) for the controls ``u`` (layout order) from ``state`` (by name)."""
        lay, model, ufix = self.lay, self.model, self.ufix
        state = dict(state)
        ct = dict(zip(lay.controls, u, strict=True))
        u_start = lay.model_inputs(model, ufix, state.__getitem__, ct.__getitem__)
        for a, k in self.ic.items():
            a1 = float(np.clip(self.acts[a] + u[k] * self.dt, lay.lower[a], lay.upper[a]))
            u[k] = (a1 - self.acts[a]) / self.dt
            state[a] = self.acts[a] = a1
        u_end = lay.model_inputs(model, ufix, state.__getitem__, ct.__getitem__)
        self.applied.extend([u.copy()] * self.substeps)
        return u_start, u_end

    def columns(self, res) -> None:
        """The applied controls ``u_<name>`` and the actuator columns, into the run ``res``."""
        U = np.array(self.applied[:len(res.t)])
        if len(U) > 1:
            U[0] = U[1]
        for k, n in enumerate(self.lay.controls):
            if f"u_{n}" not in res.columns:
                res.columns[f"u_{n}"] = U[:, k]
        res.columns.update(self.lay.spec.actuator_columns(res.columns))
