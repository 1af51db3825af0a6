"""The baseline: a pure-pursuit steering controller driving the same path.

It gives the optimiser its initial guess and the reference its results are compared
with. Every ``dt`` seconds the controller projects the front CG on the path, takes the
look-ahead point a distance ``lookahead`` further along it, computes the pure-pursuit
curvature kappa = 2 sin(alpha) / d to that point (alpha its bearing in the front
frame, d its distance), converts the curvature to the no-slip articulation angle
(:func:`zeta_for_curvature`) and commands the articulation rate k_p (zeta_d - zeta),
clipped to the rate and angle bounds. Track speed and biases stay fixed. The vehicle
is integrated by IDAS over each control period (zero-order hold). The run ends when
the front CG reaches the end of the path.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from dynamics.interrupt import check, interruptible
from dynamics.model import Model
from dynamics.simulate import SimResult, ZohStepper, result_from_states

from .problem import Problem

__all__ = ["PurePursuit", "zeta_for_curvature", "run_baseline"]


def zeta_for_curvature(kappa, l_front: float, l_rear: float):
    """No-slip articulation angle (rad) of front-CG path curvature ``kappa`` (1/m).

    Inverts kappa = sin(zeta) / (l' + l cos(zeta)) (turning centre where the lateral
    axes through both CGs meet).
    """
    kappa = np.asarray(kappa, float)
    return np.arctan(kappa * l_front) + np.arcsin(
        np.clip(kappa * l_rear / np.sqrt(1 + (kappa * l_front) ** 2), -1, 1))


@dataclasses.dataclass(frozen=True)
class PurePursuit:
    """Pure-pursuit articulation controller.

    Attributes
    ----------
    lookahead : float or None
        Look-ahead distance along the path, m (default: a quarter of the CG-to-CG
        length, (l + l') / 4; short, so that the path is followed closely).
    gain : float
        k_p, articulation-rate gain, 1/s.
    dt : float
        Control period, s (zero-order hold).
    """

    lookahead: float | None = None
    gain: float = 5.0
    dt: float = 0.05


@interruptible()
def run_baseline(problem: Problem, model: Model, controller: PurePursuit = PurePursuit(),
                 substeps: int = 1) -> SimResult:
    """Drive ``problem.path`` with the controller.

    Returns a :class:`SimResult` with the columns ``s_path`` and ``e_y`` (projection of
    the front CG on the path) added; ``substeps`` output points per control period.
    """
    pr, v = problem, problem.vehicle
    path = pr.path
    lf, lr = v.joint.front_to_joint, v.joint.joint_to_rear
    Ld = controller.lookahead or (lf + lr) / 4
    p = model.p_value(v)
    x = np.zeros(model.nx)
    x0p = path.pose(0.0)
    x[0], x[1], x[2], x[3] = x0p[0], x0p[1], x0p[2], pr.speed
    u = model.default_inputs(pr.speed)
    i_rate = model.input_names.index("steer_rate")
    z = np.array(model.solve_z(model.z_guess(x, u, p), x, u, p)).ravel()
    stepper = ZohStepper(model, "idas", substeps, rtol=1e-8, atol=1e-9)
    ts, xs, zs, us = [0.0], [x], [z], [u.copy()]
    t, s_now = 0.0, 0.0
    t_max = 4.0 * path.length / pr.speed
    message = "ok"
    while True:
        s_arr, _ = path.to_frenet(x[0], x[1], s_hint=s_now)
        s_now = float(s_arr[0])
        if s_now >= path.length - 1e-9 or t >= t_max:
            break
        sl = min(s_now + Ld, path.length)
        px, py, _ = path.pose(sl)
        dx, dy = px - x[0], py - x[1]
        if sl >= path.length:  # extend straight beyond the end
            _, _, th_end = path.pose(path.length)
            extra = s_now + Ld - path.length
            px, py = px + extra * math.cos(th_end), py + extra * math.sin(th_end)
            dx, dy = px - x[0], py - x[1]
        d = math.hypot(dx, dy)
        alpha = math.atan2(dy, dx) - x[2]
        kappa = 2 * math.sin(alpha) / max(d, 1e-6)
        zeta_d = float(zeta_for_curvature(kappa, lf, lr))
        zeta_d = float(np.clip(zeta_d, -pr.zeta_max, pr.zeta_max))
        rate = float(np.clip(controller.gain * (zeta_d - x[6]), -pr.rate_max, pr.rate_max))
        u = u.copy()
        u[i_rate] = rate
        try:
            X, Z = stepper.step(x, z, u, controller.dt, p)
        except RuntimeError as err:
            check()
            message = f"baseline integration failed at t = {t:.3g} s ({err!s:.60})"
            break
        ts += list(t + controller.dt * np.arange(1, substeps + 1) / substeps)
        xs += list(X)
        zs += list(Z)
        us += [u] * substeps
        x, z, t = X[-1], Z[-1], t + controller.dt
    res = result_from_states(model, ts, xs, zs, us, p, {"controller": dataclasses.asdict(
        controller), "lookahead_m": Ld, "message": message}, warn=False)
    s_all, e_all = path.to_frenet(res["x_front"], res["y_front"],
                                  s_hint=np.linspace(0, s_now, len(res.t)))
    res.columns["s_path"] = s_all
    res.columns["e_y"] = e_all
    res.success = message == "ok" and s_now >= path.length - 1e-9
    if not res.success and message == "ok":
        res.stats["message"] = f"did not reach the end of the path in {t_max:.3g} s"
    return res
