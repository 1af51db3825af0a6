"""The baseline: a pure-pursuit steering controller driving the same path.

It gives the optimiser its initial guess and the reference its results are compared
with. Every ``dt`` seconds the controller projects the front CG on the path, takes the
look-ahead point a distance ``lookahead`` further along it and computes the
pure-pursuit curvature kappa = 2 sin(alpha) / d to that point (alpha its bearing in
the front frame, d its distance). Then, by layout:

- articulated: the curvature becomes the no-slip articulation angle
  (:func:`zeta_for_curvature`) and the command is the articulation rate
  k_p (zeta_d - zeta), clipped to the rate and angle bounds;
- skid steering (single, coupled): the curvature becomes a yaw rate r_d = V0 kappa and
  a track speed difference dv_d = B (r_d + k_r (r_d - r)) (the no-slip value plus
  yaw-rate feedback, which makes up for the track slip of skid steering); dv moves
  towards it at the rate k_p (dv_d - dv), clipped to the problem's bounds on dv and its
  rate, so the track speeds ramp within each period.

Mean track speed and biases stay fixed. The vehicle is integrated by IDAS over each
control period. The run ends when the front CG reaches the end of the path.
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
        k_p, gain of the articulation rate (articulated) or of the rate of the track
        speed difference (skid steering), 1/s.
    dt : float
        Control period, s.
    yaw_gain : float
        k_r, skid steering only: yaw-rate feedback gain, dimensionless.
    """

    lookahead: float | None = None
    gain: float = 5.0
    dt: float = 0.05
    yaw_gain: float = 2.0


@interruptible()
def run_baseline(problem: Problem, model: Model, controller: PurePursuit = PurePursuit(),
                 substeps: int = 1) -> SimResult:
    """Drive ``problem.path`` with the controller.

    Returns a :class:`SimResult` with the columns ``s_path`` and ``e_y`` (projection of
    the front CG on the path) added; ``substeps`` output points per control period.
    """
    pr, v = problem, problem.vehicle
    path = pr.path
    skid = v.layout != "articulated"
    if v.layout == "single":
        lf = lr = v.front.contact_length / 2
    else:
        lf, lr = v.joint.front_to_joint, v.joint.joint_to_rear
    Ld = controller.lookahead or (lf + lr) / 4
    p = model.p_value(v)
    x = np.zeros(model.nx)
    x0p = path.pose(0.0)
    ix = {n: k for k, n in enumerate(model.state_names)}
    x[ix["X"]], x[ix["Y"]], x[ix["theta"]], x[ix["vx"]] = x0p[0], x0p[1], x0p[2], pr.speed
    u = model.default_inputs(pr.speed, v)
    names = model.input_names
    if skid:
        i_l, i_r = names.index("vt_left"), names.index("vt_right")
        dv, rates = 0.0, [0.0]
    else:
        i_rate = names.index("steer_rate")
    z = np.array(model.solve_z(model.z_guess(x, u, p), x, u, p)).ravel()
    stepper = ZohStepper(model, "idas", substeps, rtol=1e-8, atol=1e-9)
    ts, xs, zs, us = [0.0], [x], [z], [u.copy()]
    t, s_now = 0.0, 0.0
    t_max = 4.0 * path.length / pr.speed
    message = "ok"
    while True:
        s_arr, _ = path.to_frenet(x[ix["X"]], x[ix["Y"]], s_hint=s_now)
        s_now = float(s_arr[0])
        if s_now >= path.length - 1e-9 or t >= t_max:
            break
        sl = min(s_now + Ld, path.length)
        px, py, _ = path.pose(sl)
        dx, dy = px - x[ix["X"]], py - x[ix["Y"]]
        if sl >= path.length:  # extend straight beyond the end
            _, _, th_end = path.pose(path.length)
            extra = s_now + Ld - path.length
            px, py = px + extra * math.cos(th_end), py + extra * math.sin(th_end)
            dx, dy = px - x[ix["X"]], py - x[ix["Y"]]
        d = math.hypot(dx, dy)
        alpha = math.atan2(dy, dx) - x[ix["theta"]]
        kappa = 2 * math.sin(alpha) / max(d, 1e-6)
        u = u.copy()
        u_end = u
        if skid:
            r_d = pr.speed * kappa
            dv_d = v.front.tread * (r_d + controller.yaw_gain * (r_d - x[ix["r"]]))
            dv_d = float(np.clip(dv_d, -pr.dv_max, pr.dv_max))
            rate = float(np.clip(controller.gain * (dv_d - dv), -pr.dv_rate_max,
                                 pr.dv_rate_max))
            dv1 = float(np.clip(dv + rate * controller.dt, -pr.dv_max, pr.dv_max))
            rate = (dv1 - dv) / controller.dt
            u[i_l], u[i_r] = pr.speed - dv / 2, pr.speed + dv / 2
            u_end = u.copy()
            u_end[i_l], u_end[i_r] = pr.speed - dv1 / 2, pr.speed + dv1 / 2
        else:
            zeta_d = float(zeta_for_curvature(kappa, lf, lr))
            zeta_d = float(np.clip(zeta_d, -pr.zeta_max, pr.zeta_max))
            rate = float(np.clip(controller.gain * (zeta_d - x[ix["zeta"]]), -pr.rate_max,
                                 pr.rate_max))
            u[i_rate] = rate
        try:
            X, Z = stepper.step(x, z, u, controller.dt, p, u_end)
        except RuntimeError as err:
            check()
            message = f"baseline integration failed at t = {t:.3g} s ({err!s:.60})"
            break
        frac = np.arange(1, substeps + 1) / substeps
        ts += list(t + controller.dt * frac)
        xs += list(X)
        zs += list(Z)
        us += list(u + frac[:, None] * (u_end - u))
        x, z, t = X[-1], Z[-1], t + controller.dt
        if skid:
            dv = dv1
            rates += [rate] * substeps
    res = result_from_states(model, ts, xs, zs, us, p, {"controller": dataclasses.asdict(
        controller), "lookahead_m": Ld, "message": message}, warn=False)
    s_all, e_all = path.to_frenet(res["x_front"], res["y_front"],
                                  s_hint=np.linspace(0, s_now, len(res.t)))
    res.columns["s_path"] = s_all
    res.columns["e_y"] = e_all
    if skid:  # the actuator state and its rate (held over the period ending at a row)
        res.columns["dv"] = res.columns["u_vt_right"] - res.columns["u_vt_left"]
        rates[0] = rates[1] if len(rates) > 1 else 0.0
        res.columns["u_dv_rate"] = np.array(rates)
    res.success = message == "ok" and s_now >= path.length - 1e-9
    if not res.success and message == "ok":
        res.stats["message"] = f"did not reach the end of the path in {t_max:.3g} s"
    return res
