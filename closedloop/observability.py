"""Which parameters the vehicle's sensors tell apart on a manoeuvre, from the linearisation.

About an operating point (straight running or a steady turn,
:func:`dynamics.linear.operating_point`)
the model is linearised with the estimated parameters ``theta`` appended to its body
states as constants (d theta / dt = 0): A = [[df/dx, df/dtheta], [0, 0]], and the
measurements (:func:`closedloop.estimation.measured_quantities`: the body states and
each sprocket's speed and force) C = [dh/dx, dh/dtheta], the algebraic unknowns
eliminated by the implicit function theorem (:attr:`Model.closed`), so the Jacobians are
exact. Two answers per parameter:

- **rank**: whether its direction lies outside the unobservable subspace of the sampled
  system over ``duration``, the null space of [C; C Phi; ...; C Phi^K] (Phi = exp(A
  sample), K samples), with the states scaled by the measurement noise and the
  parameters by their nominal values (singular values below :data:`RANK_TOL` of the
  largest count as zero);
- **information**: its standard deviation after ``duration`` seconds of measurements
  every ``sample`` seconds from its prior (the estimator's ``prior_share``), with the
  estimator's measurement noise and no process noise (the inverse of the prior's
  information plus the discrete observability Gramian), as a share of its nominal
  value. A parameter whose share stays near the prior is not observable there in
  practice even where the rank says it is.

The pose (X, Y, heading) is measured directly and does not enter the motion on level
ground: it is left out.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from atvsteer.dynamics.pathframe import body_states

from .estimation import EstimatorOptions, measured_quantities

if TYPE_CHECKING:
    from atvsteer.dynamics.linear import OperatingPoint
    from atvsteer.dynamics.model import Model
    from atvsteer.dynamics.params import Vehicle

__all__ = ["Observability", "observability", "RANK_TOL"]

#: Relative singular value below which the scaled observability matrix's is zero.
RANK_TOL = 1e-9


@dataclasses.dataclass(frozen=True)
class Observability:
    """The answer of :func:`observability` for one operating point.

    Attributes
    ----------
    parameters : tuple of str
    observable : dict
        Parameter -> whether the rank test finds it observable.
    sd_share : dict
        Parameter -> its standard deviation after ``duration`` s, over its nominal value.
    prior_share : float
        The prior's (the same for every parameter).
    rank, size : int
        The scaled observability matrix's rank and the augmented state's size.
    duration, sample : float
        s.
    """

    parameters: tuple[str, ...]
    observable: dict
    sd_share: dict
    prior_share: float
    rank: int
    size: int
    duration: float
    sample: float


def observability(model: Model, op: OperatingPoint, options: EstimatorOptions,
                  vehicle: Vehicle | None = None, duration: float = 2.5,
                  sample: float = 0.1) -> Observability:
    """Whether each of ``options.parameters`` is observable about ``op`` (module docstring).

    Parameters
    ----------
    model : Model
        Level ground (on a slope the motion depends on the pose).
    op : OperatingPoint
        The steady motion.
    options : EstimatorOptions
        The parameters, their prior and the measurement noise.
    vehicle : Vehicle, optional
        The vehicle (default the model's): the nominal parameters.
    duration : float
        The time the information is gathered over, s (2.5 s: 5 m at 2 m/s).
    sample : float
        The measurement sample, s.
    """
    from scipy.linalg import expm

    if not model.vehicle.ground.is_level:
        raise ValueError("observability: on level ground only (on a slope the motion "
                         "depends on the pose, which this analysis leaves out)")
    v = vehicle or model.vehicle
    names = list(model.param_names)
    params = options.parameters
    for n in params:
        if n not in names:
            raise ValueError(f"parameters: {n!r} is not a parameter of this vehicle's model")
    idx = [names.index(n) for n in params]
    body = body_states(model.state_names)
    ib = [model.state_names.index(n) for n in body]
    meas, sd = measured_quantities(v, model.state_names, options)
    keep = [k for k, n in enumerate(meas) if n not in model.state_names or n in body]
    meas, sd = [meas[k] for k in keep], sd[keep]
    x = ca.MX.sym("x", len(body))
    th = ca.MX.sym("theta", len(idx))
    p = ca.MX.sym("p", len(names))
    pe = ca.vertsplit(p)
    for j, i in enumerate(idx):
        pe[i] = th[j]
    xfull = ca.vertsplit(ca.DM(op.x))
    for j, i in enumerate(ib):
        xfull[i] = x[j]
    xdot, y, _ = model.closed(ca.vertcat(*xfull), op.u, ca.vertcat(*pe))
    f = ca.vertcat(*[xdot[i] for i in ib])
    h = ca.vertcat(*[x[body.index(n)] if n in body else y[model.index(n)] for n in meas])
    xi = ca.vertcat(x, th)
    fn = ca.Function("observability", [x, th, p], [ca.jacobian(f, xi), ca.jacobian(h, xi)])
    p0 = model.p_value(v)
    th0 = p0[idx]
    A, C = (np.array(a, float) for a in fn(op.x[ib], th0, p0))
    nb, nth = len(body), len(idx)
    bad = ~(np.isfinite(A).all(axis=0) & np.isfinite(C).all(axis=0))
    if bad.any():
        what = [*body, *params][int(np.flatnonzero(bad)[0])]
        raise ValueError(f"observability: the model's derivative with respect to {what} is "
                         "not finite at this operating point")
    Aa = np.zeros((nb + nth, nb + nth))
    Aa[:nb, :] = A
    # scaled: states by their measurement noise, parameters by their nominal values
    scale = np.concatenate([sd[[meas.index(n) for n in body]], th0])
    As = Aa * scale[None, :] / scale[:, None]
    Cs = C * scale[None, :] / sd[:, None]
    size = nb + nth
    # the sampled system's observability matrix over the duration [C; C Phi; ...]: its
    # powers stay bounded where the continuous one's span the stiff modes' scales
    Phi = expm(As * sample)
    blocks, Pk = [], np.eye(size)
    for _ in range(int(round(duration / sample)) + 1):
        blocks.append(Cs @ Pk)
        Pk = Phi @ Pk
    obs = np.vstack(blocks)
    _, s_val, Vt = np.linalg.svd(obs)
    rank = int(np.sum(s_val > RANK_TOL * s_val[0]))
    null = Vt[rank:]
    observable = {nm: bool(np.all(np.abs(null[:, nb + j]) < 1e-6)) if len(null) else True
                  for j, nm in enumerate(params)}
    # information over the duration (the discrete Gramian O' O) from the prior
    info = np.diag(np.concatenate([np.ones(nb), np.full(nth, 1 / options.prior_share**2)]))
    info = info + obs.T @ obs
    cov = np.linalg.inv(info)
    share = {nm: float(np.sqrt(cov[nb + j, nb + j])) for j, nm in enumerate(params)}
    return Observability(tuple(params), observable, share, options.prior_share, rank, size,
                         duration, sample)
