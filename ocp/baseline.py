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

Mean track speed and biases stay fixed. The loop (projection, IDAS over each control
period, the end of the run) is :func:`ocp.drive.drive`.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from atvsteer.dynamics.interrupt import interruptible
from atvsteer.dynamics.model import Model
from atvsteer.dynamics.simulate import SimResult

from .drive import drive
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
                 substeps: int = 1, p=None) -> SimResult:
    """Drive ``problem.path`` with the controller (the loop of :func:`ocp.drive.drive`).

    Returns a :class:`SimResult` with the columns ``s_path`` and ``e_y`` (projection of
    the front CG on the path) added; ``substeps`` output points per control period.
    ``p``: the parameter vector of the vehicle driven (default: the problem's).
    """
    pr, v = problem, problem.vehicle
    path = pr.path
    skid = v.layout != "articulated"
    if v.layout == "single":
        lf = lr = v.front.contact_length / 2
    else:
        lf, lr = v.joint.front_to_joint, v.joint.joint_to_rear
    Ld = controller.lookahead or (lf + lr) / 4
    ufix = model.default_inputs(pr.speed, v)
    names = model.input_names
    act = {"dv": 0.0, "rates": [0.0]}  # the skid-steering actuator state and its rates
    if skid:
        i_l, i_r = names.index("vt_left"), names.index("vt_right")
    else:
        i_rate = names.index("steer_rate")

    def policy(obs):
        x = obs.state
        sl = min(obs.s + Ld, path.length)
        px, py, _ = path.pose(sl)
        if sl >= path.length:  # extend straight beyond the end
            _, _, th_end = path.pose(path.length)
            extra = obs.s + Ld - path.length
            px, py = px + extra * math.cos(th_end), py + extra * math.sin(th_end)
        dx, dy = px - x["X"], py - x["Y"]
        d = math.hypot(dx, dy)
        alpha = math.atan2(dy, dx) - x["theta"]
        kappa = 2 * math.sin(alpha) / max(d, 1e-6)
        u = ufix.copy()
        if not skid:
            zeta_d = float(zeta_for_curvature(kappa, lf, lr))
            zeta_d = float(np.clip(zeta_d, -pr.zeta_max, pr.zeta_max))
            u[i_rate] = float(np.clip(controller.gain * (zeta_d - x["zeta"]), -pr.rate_max,
                                      pr.rate_max))
            return u, u
        dv = act["dv"]
        r_d = pr.speed * kappa
        dv_d = v.front.tread * (r_d + controller.yaw_gain * (r_d - x["r"]))
        dv_d = float(np.clip(dv_d, -pr.dv_max, pr.dv_max))
        rate = float(np.clip(controller.gain * (dv_d - dv), -pr.dv_rate_max, pr.dv_rate_max))
        dv1 = float(np.clip(dv + rate * controller.dt, -pr.dv_max, pr.dv_max))
        rate = (dv1 - dv) / controller.dt
        u[i_l], u[i_r] = pr.speed - dv / 2, pr.speed + dv / 2
        u_end = u.copy()
        u_end[i_l], u_end[i_r] = pr.speed - dv1 / 2, pr.speed + dv1 / 2
        act["dv"] = dv1
        act["rates"] += [rate] * substeps
        return u, u_end

    def columns(res):
        if skid:  # the actuator state and its rate (held over the period ending at a row)
            res.columns["dv"] = res.columns["u_vt_right"] - res.columns["u_vt_left"]
            rates = act["rates"][:len(res.t)]
            rates[0] = rates[1] if len(rates) > 1 else 0.0
            res.columns["u_dv_rate"] = np.array(rates)

    return drive(pr, model, policy, controller.dt, p=p, substeps=substeps,
                 stats={"controller": dataclasses.asdict(controller), "lookahead_m": Ld},
                 columns=columns)
