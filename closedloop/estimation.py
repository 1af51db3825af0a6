"""Online estimation of the vehicle's state and of chosen parameters from its sensors.

What the vehicle measures every sample (:func:`measured_quantities`): its states (the
pose from the path errors' sensors, the body velocities, every joint's angle and rate)
and, per track, the sprocket's speed ``vt_<unit>_<side>`` and force
``F_<unit>_<side>`` (its torque over the sprocket radius): the model outputs a
drivetrain's sensors give. From them an estimator tracks the model state and
parameters ``theta`` that the ground or the payload change (``terrain.mu0``,
``terrain.slip_constant``, a soil's keys, ``front.mass``, ``front.cg_height``, ...: any
entry of the model's parameter vector), modelled as random walks.

- **The discrete model** (:class:`DiscreteModel`): one sample of the model (its inputs
  ramped from the start to the end values, as the loop applies them) by CasADi's Radau
  IIA collocation integrator (3 stages, order 5, L-stable; ``elements`` finite
  elements per sample), with its Jacobian with respect to the state and ``theta`` by
  CasADi's derivatives through the collocation equations (exact for the discrete map).
  Assumption: the prediction of a 0.1 s sample by one element agrees with IDAS to about
  1e-4 m/s (``tests/test_estimation.py``), far below the process noise it is tuned for;
  IDAS's own sensitivities cost 30 times more.
- **EKF** (:class:`Ekf`): the extended Kalman filter on that map, the Joseph form of the
  covariance update, the heading's innovation wrapped to [-pi, pi), each parameter
  projected into [:data:`THETA_RANGE`] times its nominal value.
- **MHE** (:class:`Mhe`): moving-horizon estimation over the last ``horizon`` samples,
  the least squares of the arrival cost (the EKF's covariance update carried along the
  window's first sample), the measurement residuals and the process noise (the
  multiple-shooting gaps), weighted by the noise settings; the parameters constant over
  the window. It is solved by Gauss-Newton steps (``iterations`` per sample, one: the
  real-time MHE of Kuehl, Diehl et al. 2011), each a QP with the parameters' bounds solved
  by the QP solver CasADi ships (``qp``), warm-started from the last window shifted.
  Until the window is full it is the EKF.
- **A failed step** (a QP that fails, an integration that fails, a non-finite
  estimate) keeps the prediction (the last estimate carried one sample on; the last
  estimate itself where the prediction is what failed) and says so in its record
  (``estimator_fallback``, ``estimator_status``); the loop goes on.

Noise settings (:class:`EstimatorOptions`): measurement standard deviations per
measured quantity (:data:`MEASUREMENT_SD`), process noise per state kind
(:data:`PROCESS_SD`, a white noise's standard deviation over one second), the
parameters' prior standard deviation and random walk, both as shares of their nominal
values. Which parameters the measurements can tell apart on a manoeuvre is
:func:`closedloop.observability.observability`'s question.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from atvsteer.ocp.disturbance import noise_of
from atvsteer.ocp.drive import wrap

from .rti import _Buffered, quiet_qp_options

if TYPE_CHECKING:
    from atvsteer.dynamics.model import Model
    from atvsteer.dynamics.params import Vehicle

__all__ = ["KINDS", "MEASUREMENT_SD", "PROCESS_SD", "THETA_RANGE", "EstimatorOptions",
           "DiscreteModel", "Ekf", "Mhe", "make_estimator", "measured_quantities",
           "measured_outputs", "settling", "SETTLE_SHARE"]

#: The estimators (``[estimator] kind``).
KINDS = ("ekf", "mhe")

#: The estimator's measurement noise, standard deviation per measured quantity (SI
#: units): the path errors' sensors (``e_y`` on X and Y, m; ``e_psi`` on the heading,
#: rad), the body velocities (m/s, rad/s), each joint's angle (rad) and rate (rad/s),
#: each sprocket's speed (m/s) and force (N). What the filter assumes, not what the
#: plant's sensors do (``[disturbance] noise``).
MEASUREMENT_SD: dict[str, float] = {
    "e_y": 0.01, "e_psi": 0.005, "vx": 0.02, "vy": 0.02, "r": 0.005, "zeta": 0.002,
    "zeta_rate": 0.005, "track_speed": 0.01, "track_force": 200.0}

#: The estimator's process noise per state kind, the standard deviation a white noise
#: adds over one second (m, rad, m/s, rad/s per sqrt(s)): the model's error.
PROCESS_SD: dict[str, float] = {
    "position": 0.01, "heading": 0.005, "vx": 0.1, "vy": 0.1, "r": 0.05, "zeta": 0.005,
    "zeta_rate": 0.05}

#: An estimated parameter stays within these shares of its nominal value.
THETA_RANGE = (0.1, 3.0)

#: The relative error of an estimate that counts as settled (:func:`settling`).
SETTLE_SHARE = 0.1


@dataclasses.dataclass(frozen=True)
class EstimatorOptions:
    """Settings of the online estimator (module docstring).

    Attributes
    ----------
    kind : {"ekf", "mhe"}
    parameters : tuple of str
        The model parameters estimated (names of the model's parameter vector, e.g.
        ``terrain.mu0``); may be empty (the state only).
    noise : dict
        Measurement standard deviations that replace :data:`MEASUREMENT_SD`'s (keys as
        there, SI units, > 0).
    process : dict
        Process-noise standard deviations over one second that replace
        :data:`PROCESS_SD`'s (keys as there, > 0).
    prior_share : float
        The parameters' prior standard deviation, a share of their nominal values.
    walk_share : float
        Their random walk: the standard deviation over one second, a share of their
        nominal values.
    walk : dict
        Parameter -> its own random walk (a share as ``walk_share``, >= 0; 0: constant
        over the run, such as a payload's mass), replacing ``walk_share`` for it.
    horizon : int
        MHE: the window, samples (>= 1).
    iterations : int
        MHE: Gauss-Newton steps per sample (1: the real-time MHE).
    elements : int
        Radau finite elements per sample of the discrete model.
    qp : str
        MHE: the QP solver (a CasADi ``conic`` plugin).
    """

    kind: str = "ekf"
    parameters: tuple[str, ...] = ("terrain.mu0",)
    noise: Mapping[str, float] = dataclasses.field(default_factory=dict)
    process: Mapping[str, float] = dataclasses.field(default_factory=dict)
    prior_share: float = 0.3
    walk_share: float = 0.05
    walk: Mapping[str, float] = dataclasses.field(default_factory=dict)
    horizon: int = 8
    iterations: int = 1
    elements: int = 1
    qp: str = "daqp"

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"kind = {self.kind!r}: allowed are {', '.join(KINDS)}")
        object.__setattr__(self, "parameters", tuple(self.parameters))
        if len(set(self.parameters)) != len(self.parameters):
            raise ValueError(f"parameters: a name given twice in {list(self.parameters)}")
        for table, allowed in (("noise", MEASUREMENT_SD), ("process", PROCESS_SD)):
            for k, sd in dict(getattr(self, table)).items():
                if k not in allowed:
                    raise ValueError(f"{table}.{k}: allowed are {', '.join(allowed)}")
                if not (isinstance(sd, (int, float)) and math.isfinite(sd) and sd > 0):
                    raise ValueError(f"{table}.{k} = {sd!r}: a standard deviation > 0 (a "
                                     "zero one makes the covariance singular)")
        for k, share in dict(self.walk).items():
            if k not in self.parameters:
                raise ValueError(f"walk.{k}: not an estimated parameter (parameters: "
                                 f"{', '.join(self.parameters) or 'none'})")
            if not (isinstance(share, (int, float)) and math.isfinite(share)
                    and 0 <= share <= 10):
                raise ValueError(f"walk.{k} = {share!r}: a share in [0, 10]")
        for name in ("prior_share", "walk_share"):
            val = getattr(self, name)
            if not (isinstance(val, (int, float)) and math.isfinite(val) and 0 < val <= 10):
                raise ValueError(f"{name} = {val!r}: a share in (0, 10]")
        for name, lo, hi in (("horizon", 1, 200), ("iterations", 1, 50),
                             ("elements", 1, 20)):
            val = getattr(self, name)
            if not (isinstance(val, int) and not isinstance(val, bool) and lo <= val <= hi):
                raise ValueError(f"{name} = {val!r}: an integer in [{lo}, {hi}]")
        if not ca.has_conic(self.qp):
            raise ValueError(f"qp = {self.qp!r}: not a QP solver of this CasADi")

    def measurement_sd(self) -> dict[str, float]:
        """:data:`MEASUREMENT_SD` with this estimator's replacements."""
        return {**MEASUREMENT_SD, **dict(self.noise)}

    def process_sd(self) -> dict[str, float]:
        """:data:`PROCESS_SD` with this estimator's replacements."""
        return {**PROCESS_SD, **dict(self.process)}


def measured_outputs(vehicle: Vehicle) -> tuple[str, ...]:
    """The model outputs the vehicle's drivetrain measures: each sprocket's speed and force.

    Parameters
    ----------
    vehicle : Vehicle
        Any layout (its units, front to rear).
    """
    return tuple(f"{q}_{u}_{side}" for u in vehicle.structure.units
                 for side in ("left", "right") for q in ("vt", "F"))


def _state_kinds(vehicle: Vehicle, state_names: Sequence[str]) -> dict[str, tuple[str, str]]:
    """State -> (its measurement key, its process key)."""
    meas = noise_of(vehicle.structure)
    out = {}
    for n in state_names:
        if n in ("X", "Y"):
            out[n] = ("e_y", "position")
        elif n == "theta":
            out[n] = ("e_psi", "heading")
        elif n in meas:
            out[n] = (meas[n], meas[n])
        else:
            raise ValueError(f"state {n!r}: no sensor measures it (the estimator knows "
                             f"{', '.join(meas)})")
    return out


def measured_quantities(vehicle: Vehicle, state_names: Sequence[str],
                        options: EstimatorOptions) -> tuple[list[str], np.ndarray]:
    """The measurement vector's entries (states, then sprocket outputs) and their sd.

    Parameters
    ----------
    vehicle : Vehicle
        The plan's vehicle.
    state_names : sequence of str
        The model's states.
    options : EstimatorOptions
        Its measurement noise settings.
    """
    sd = options.measurement_sd()
    kinds = _state_kinds(vehicle, state_names)
    names = list(state_names) + list(measured_outputs(vehicle))
    sds = [sd[kinds[n][0]] for n in state_names]
    sds += [sd["track_speed" if n.startswith("vt_") else "track_force"]
            for n in measured_outputs(vehicle)]
    return names, np.array(sds, float)


class DiscreteModel:
    """One sample of the model and the measurement, with their Jacobians (module docstring).

    Parameters
    ----------
    model : Model
    vehicle : Vehicle
        The plan's vehicle: the nominal parameter vector, into which ``theta`` goes.
    parameters : sequence of str
        The estimated parameters.
    elements : int
        Radau finite elements per sample.
    """

    def __init__(self, model: Model, vehicle: Vehicle, parameters: Sequence[str],
                 elements: int = 1):
        from atvsteer.dynamics.simulate import radau_options

        names = list(model.param_names)
        for n in parameters:
            if n not in names:
                raise ValueError(f"parameters: {n!r} is not a parameter of this vehicle's "
                                 f"model (e.g. {', '.join(names[-8:])})")
        self.model, self.parameters = model, tuple(parameters)
        self.idx = [names.index(n) for n in parameters]
        self.p = model.p_value(vehicle)
        self.theta0 = self.p[self.idx].copy()
        if np.any(self.theta0 <= 0):
            bad = self.parameters[int(np.flatnonzero(self.theta0 <= 0)[0])]
            raise ValueError(f"parameters: {bad!r} is not positive in the plan's vehicle; "
                             "the estimator bounds a parameter by shares of its value")
        self.outputs = measured_outputs(vehicle)
        key = ("estimator", self.parameters, self.outputs, elements)
        if key not in model.cache:
            model.cache[key] = self._build(elements, radau_options(elements))
        self.step_fn, self.meas_fn = model.cache[key]

    def _build(self, elements: int, radau: dict):
        from atvsteer.dynamics.simulate import zoh_dae

        m = self.model
        nx, nz, nu, npar, nth = m.nx, m.nz, m.nu, len(m.param_names), len(self.idx)
        integ = ca.integrator("estimator_step", "collocation", zoh_dae(m), 0.0, 1.0, radau)
        X, Z, TH = ca.MX.sym("x", nx), ca.MX.sym("z", nz), ca.MX.sym("theta", nth)
        U0, U1, U = ca.MX.sym("u0", nu), ca.MX.sym("u1", nu), ca.MX.sym("u", nu)
        P, DT = ca.MX.sym("p", npar), ca.MX.sym("dt")
        pe = ca.vertsplit(P)
        for j, i in enumerate(self.idx):
            pe[i] = TH[j]
        PE = ca.vertcat(*pe)
        r = integ(x0=X, z0=Z, p=ca.vertcat(DT, U0, U1, PE))
        xi = ca.vertcat(X, TH)
        step = ca.Function("estimator_step", [X, Z, TH, U0, U1, P, DT],
                           [r["xf"], r["zf"], ca.jacobian(r["xf"], xi)],
                           ["x", "z", "theta", "u0", "u1", "p", "dt"], ["xf", "zf", "A"])
        zs = m.solve_z(Z, X, U, PE)
        _, _, y, _ = m.dae(X, zs, U, PE)
        h = ca.vertcat(X, *[y[m.index(n)] for n in self.outputs])
        meas = ca.Function("estimator_measurement", [X, Z, TH, U, P],
                           [h, ca.jacobian(h, xi), zs],
                           ["x", "z0", "theta", "u", "p"], ["h", "H", "z"])
        return step, meas

    def step(self, x, z, theta, u0, u1, dt: float):
        """(x_next, z_next, A = d x_next / d(x, theta)) over one sample ``dt`` (s)."""
        out = self.step_fn(x, z, theta, u0, u1, self.p, dt)
        return (np.array(out[0]).ravel(), np.array(out[1]).ravel(), np.array(out[2]))

    def measure(self, x, z, theta, u):
        """(h, H = dh / d(x, theta), z) at state ``x``, inputs ``u``."""
        out = self.meas_fn(x, z, theta, u, self.p)
        return np.array(out[0]).ravel(), np.array(out[1]), np.array(out[2]).ravel()


class _Base:
    """What the EKF and the MHE share: the noise matrices, bounds and records."""

    def __init__(self, model: Model, vehicle: Vehicle, options: EstimatorOptions,
                 dt: float):
        self.options, self.dt = options, float(dt)
        self.dm = DiscreteModel(model, vehicle, options.parameters, options.elements)
        self.nx, self.nth = model.nx, len(options.parameters)
        self.meas_names, self.r_sd = measured_quantities(vehicle, model.state_names,
                                                         options)
        kinds = _state_kinds(vehicle, model.state_names)
        psd = options.process_sd()
        th0 = self.dm.theta0
        q = [psd[kinds[n][1]] for n in model.state_names]
        walk = dict(options.walk)
        q += [walk.get(n, options.walk_share) * t for n, t in zip(options.parameters, th0,
                                                                    strict=True)]
        #: process-noise covariance over one sample
        self.Q = np.diag(np.square(q) * self.dt)
        self.R = np.diag(np.square(self.r_sd))
        self.lo, self.hi = THETA_RANGE[0] * th0, THETA_RANGE[1] * th0
        self.i_theta = model.state_names.index("theta")
        self.prior_sd = options.prior_share * th0
        #: the estimate (state, algebraic guess, parameters, covariance); ``started``
        #: once :meth:`start` set them from a measurement
        self.x = np.zeros(self.nx)
        self.z = np.zeros(model.nz)
        self.theta = th0.copy()
        self.P = np.eye(self.nx + self.nth)
        self.started = False
        self._prepared: tuple | None = None

    @property
    def parameters(self) -> tuple[str, ...]:
        return self.options.parameters

    def _innovation(self, y, h):
        e = np.asarray(y, float) - h
        e[self.i_theta] = wrap(e[self.i_theta])
        return e

    def start(self, x_meas: np.ndarray, z_guess: np.ndarray) -> None:
        """Start from the first measured state and the nominal parameters."""
        self.x = np.asarray(x_meas, float).copy()
        self.z = np.asarray(z_guess, float).copy()
        self.theta = self.dm.theta0.copy()
        self.P = np.diag(np.concatenate([np.square(self.r_sd[:self.nx]),
                                         np.square(self.prior_sd)]))
        self.started = True

    def _record(self, t0: float, status: str, fallback: bool) -> dict:
        sd = np.sqrt(np.maximum(np.diag(self.P)[self.nx:], 0.0))
        rec = {"estimator_status": status, "estimator_fallback": fallback,
               "estimator_s": time.perf_counter() - t0}
        for k, n in enumerate(self.parameters):
            rec[f"est_{n}"] = float(self.theta[k])
            rec[f"est_{n}_sd"] = float(sd[k])
        return rec

    def _propagated(self, A: np.ndarray, P: np.ndarray) -> np.ndarray:
        """The covariance ``P`` of (x, theta) one sample on, the state's Jacobian ``A``."""
        F = np.eye(self.nx + self.nth)
        F[:self.nx, :] = A
        return F @ P @ F.T + self.Q

    def _predict(self, u0, u1):
        """The estimate and its covariance one sample on (the EKF's prediction)."""
        xf, zf, A = self.dm.step(self.x, self.z, self.theta, u0, u1, self.dt)
        return xf, zf, self._propagated(A, self.P)

    def _gain(self, x, theta, z, P, u):
        """What the EKF's update at (x, theta) needs but the measurement: (h, z, K, P+).

        The predicted measurement, the algebraic unknowns there, the Kalman gain and the
        updated covariance (Joseph form), none of which depends on the measured values.
        """
        h, H, z = self.dm.measure(x, z, theta, u)
        S = H @ P @ H.T + self.R
        K = np.linalg.solve(S, H @ P).T
        ImKH = np.eye(len(x) + len(theta)) - K @ H
        P = ImKH @ P @ ImKH.T + K @ self.R @ K.T
        return h, z, K, 0.5 * (P + P.T)

    def _apply(self, x, theta, gain, y):
        """The EKF's update of (x, theta) with measurement ``y`` and a :meth:`_gain`."""
        h, z, K, P = gain
        xi = np.concatenate([x, theta]) + K @ self._innovation(y, h)
        return xi[:self.nx], np.clip(xi[self.nx:], self.lo, self.hi), z, P

    def _correct(self, x, theta, z, P, y, u):
        """The EKF's measurement update of (x, theta) with covariance P (Joseph form)."""
        return self._apply(x, theta, self._gain(x, theta, z, P, u), y)

    def _take_prepared(self, inputs: tuple) -> tuple | None:
        """What :meth:`prepare` left for an update with ``inputs`` (None: nothing for them).

        A preparation holds for the very inputs it was given; it is used up either way.
        """
        prep, self._prepared = self._prepared, None
        if prep is None or not all(a is b for a, b in zip(prep[0], inputs, strict=True)):
            return None
        return prep


class Ekf(_Base):
    """The extended Kalman filter of the state and the parameters (module docstring).

    Parameters
    ----------
    model : Model
    vehicle : Vehicle
        The plan's vehicle (the nominal parameters).
    options : EstimatorOptions
    dt : float
        The sample time, s.
    """

    def prepare(self, u0: np.ndarray, u1: np.ndarray, u_now: np.ndarray) -> None:
        """The prediction over the period just started, and the gain at its end.

        Called once the period's controls are out (``u0``, ``u1``: the inputs at its
        start and end, ``u_now``: the sprockets' at its end), so that the next
        :meth:`update` with these inputs is the measurement's correction alone, the same
        numbers as without it.
        """
        self._prepared = None
        if not self.started:
            return
        try:
            x, z, P = self._predict(u0, u1)
        except RuntimeError as err:
            self._prepared = ((u0, u1, u_now), err, None)
            return
        try:
            gain = self._gain(x, self.theta, z, P, u_now)
        except (RuntimeError, np.linalg.LinAlgError):
            gain = None
        self._prepared = ((u0, u1, u_now), (x, z, P), gain)

    def update(self, y: np.ndarray, u0: np.ndarray | None, u1: np.ndarray | None,
               u_now: np.ndarray) -> tuple[np.ndarray, np.ndarray, dict]:
        """One sample: predict over the last period's inputs, correct with ``y``.

        ``y``: the measurement (:func:`measured_quantities`' order); ``u0``, ``u1``: the
        inputs at the start and the end of the period just driven (None at the first
        sample: the filter starts from ``y``'s states); ``u_now``: the inputs the
        sprockets have now (the end of that period). Returns (x, theta, record). Where
        :meth:`prepare` ran with these inputs, only the correction is left.
        """
        t0 = time.perf_counter()
        prep = self._take_prepared((u0, u1, u_now))
        if not self.started or u0 is None or u1 is None:
            self.start(y[:self.nx], self.z)
            return self.x, self.theta, self._record(t0, "start", False)
        if prep is not None and isinstance(prep[1], RuntimeError):
            return self.x, self.theta, self._record(
                t0, f"prediction failed ({prep[1]!s:.60}): kept the last estimate", True)
        try:
            x, z, P = prep[1] if prep is not None else self._predict(u0, u1)
        except RuntimeError as err:
            return self.x, self.theta, self._record(
                t0, f"prediction failed ({err!s:.60}): kept the last estimate", True)
        try:
            gain = prep[2] if prep is not None else self._gain(x, self.theta, z, P, u_now)
            if gain is None:
                raise np.linalg.LinAlgError("the prepared gain failed")
            xn, th, zn, Pn = self._apply(x, self.theta, gain, y)
            ok = bool(np.all(np.isfinite(xn)) and np.all(np.isfinite(Pn)))
        except (RuntimeError, np.linalg.LinAlgError):
            ok = False
        if not ok:
            self.x, self.z, self.P = x, z, P
            return self.x, self.theta, self._record(t0, "update failed: kept the prediction",
                                                    True)
        self.x, self.theta, self.z, self.P = xn, th, zn, Pn
        return self.x, self.theta, self._record(t0, "ok", False)


class Mhe(_Base):
    """Moving-horizon estimation of the state and the parameters (module docstring).

    Parameters as :class:`Ekf`.
    """

    def __init__(self, model: Model, vehicle: Vehicle, options: EstimatorOptions,
                 dt: float):
        super().__init__(model, vehicle, options, dt)
        self.M = options.horizon
        self.ekf = Ekf(model, vehicle, options, dt)
        #: the window: measurements y_0..y_M, inputs at them, the periods' inputs
        self.ys: list[np.ndarray] = []
        self.us: list[np.ndarray] = []
        self.periods: list[tuple[np.ndarray, np.ndarray]] = []
        self.X: np.ndarray | None = None  # the window's states, (M + 1, nx)
        self.Z: np.ndarray | None = None
        self.arrival: tuple[np.ndarray, np.ndarray] | None = None  # (mean, covariance)
        self.theta = self.dm.theta0.copy()
        ny, nxi = len(self.r_sd), (self.M + 1) * self.nx + self.nth
        self.Lr = 1.0 / self.r_sd
        self.Lq = np.linalg.cholesky(np.linalg.inv(self.Q[:self.nx, :self.nx]))
        self.qp = ca.conic("mhe_qp", options.qp, {"h": ca.Sparsity.dense(nxi, nxi),
                                                  "a": ca.Sparsity(0, nxi)},
                           quiet_qp_options(options.qp))
        self._qp = _Buffered(self.qp)
        self.ny = ny

    def update(self, y: np.ndarray, u0: np.ndarray | None, u1: np.ndarray | None,
               u_now: np.ndarray) -> tuple[np.ndarray, np.ndarray, dict]:
        """One sample, as :meth:`Ekf.update`: the EKF until the window is full.

        The first full window's arrival cost is the prior (the first measured state, the
        nominal parameters), so that it is the least squares over every sample so far.
        """
        t0 = time.perf_counter()
        snapshot = self._prepared[1] if self._prepared is not None else None
        prep = self._take_prepared((u0, u1, u_now))
        if prep is not None:
            # prepared: the window moved on, linearised; the measurement's residual and
            # the QP are left
            self.ys.append(np.asarray(y, float))
            return self._iterate(t0, prep[2])
        if snapshot is not None:
            self._restore(snapshot)  # prepared for other inputs
        self.ys.append(np.asarray(y, float))
        self.us.append(np.asarray(u_now, float))
        if u0 is not None and u1 is not None:
            self.periods.append((np.asarray(u0, float), np.asarray(u1, float)))
        if len(self.ys) <= self.M:  # filling the window: the EKF's estimate
            xe, the, rec = self.ekf.update(y, u0, u1, u_now)
            self.x, self.theta, self.z, self.P = xe, the, self.ekf.z, self.ekf.P
            return self.x, self.theta, self._record(t0, "ekf (filling the window)",
                                                    rec["estimator_fallback"])
        try:
            if self.arrival is None:  # the first window
                self.arrival = (np.concatenate([self.ys[0][:self.nx], self.dm.theta0]),
                                np.diag(np.concatenate([np.square(self.r_sd[:self.nx]),
                                                        np.square(self.prior_sd)])))
                self.X, self.Z = self._simulate(self.ys[0][:self.nx], self.theta)
            else:  # the window moves on by one sample
                self._shift()
        except (RuntimeError, np.linalg.LinAlgError) as err:
            return self._fallback(t0, f"shift failed: {err!s:.60}")
        return self._iterate(t0, None)

    def _iterate(self, t0: float, lin: dict | None):
        """The sample's Gauss-Newton steps (the first from a prepared ``lin``), its answer."""
        for i in range(self.options.iterations):
            try:
                ok = (self._gauss_newton_step(lin) if i == 0 and lin is not None
                      else self._gauss_newton())
            except (RuntimeError, np.linalg.LinAlgError) as err:
                return self._fallback(t0, f"failed: {err!s:.60}")
            if not ok:
                return self._fallback(t0, "QP failed")
        assert self.X is not None and self.Z is not None, "a window"
        self.x, self.z = self.X[-1], self.Z[-1]
        return self.x, self.theta, self._record(t0, "ok", False)

    def prepare(self, u0: np.ndarray, u1: np.ndarray, u_now: np.ndarray) -> None:
        """Move the window on and linearise it before the next measurement comes.

        Called once the period's controls are out (the inputs as :meth:`update` takes
        them). Where the window is full, the next :meth:`update` with these inputs is the
        newest measurement's residual and the Gauss-Newton QP alone, the same numbers as
        without it (the real-time MHE's preparation and feedback, Kuehl et al. 2011).
        While the window fills, the EKF prepares its update.
        """
        self._prepared = None
        if self.arrival is None or len(self.ys) <= self.M:
            self.ekf.prepare(u0, u1, u_now)
            return
        snapshot = self._snapshot()
        try:
            self.us.append(np.asarray(u_now, float))
            self.periods.append((np.asarray(u0, float), np.asarray(u1, float)))
            self._shift()
            lin = self._linearise(last_measured=False)
        except (RuntimeError, np.linalg.LinAlgError):
            self._restore(snapshot)  # the update tries again, and says what failed
            return
        self._prepared = ((u0, u1, u_now), snapshot, lin)

    def _snapshot(self) -> tuple:
        return (list(self.ys), list(self.us), list(self.periods), self.X, self.Z,
                self.arrival)

    def _restore(self, snapshot: tuple) -> None:
        ys, us, periods, self.X, self.Z, self.arrival = snapshot
        self.ys, self.us, self.periods = list(ys), list(us), list(periods)

    def _fallback(self, t0: float, why: str):
        """No new estimate: the window's last state as predicted (the last one carried on)."""
        if self.X is not None:
            self.x = self.X[-1]
        return self.x, self.theta, self._record(t0, f"{why}: kept the prediction", True)

    def _simulate(self, x0, theta):
        """The window's states from ``x0`` under its periods' inputs (a start)."""
        z = self.ekf.z
        X, Z = [np.asarray(x0, float)], [z]
        for u0, u1 in self.periods[-self.M:]:
            x, z, _ = self.dm.step(X[-1], z, theta, u0, u1, self.dt)
            X.append(x)
            Z.append(z)
        return np.array(X), np.array(Z)

    def _shift(self):
        """Drop the window's first sample: its arrival cost carried one sample on.

        The EKF's update of the arrival estimate with the first sample's measurement and
        its prediction to the second: the new arrival covariance; its mean is the last
        window's estimate of the second sample (and the parameters).
        """
        assert self.X is not None and self.Z is not None and self.arrival is not None
        _, P0 = self.arrival
        x1, th1, z1, P1 = self._correct(self.X[0], self.theta, self.Z[0], P0, self.ys[0],
                                        self.us[0])
        _, _, A = self.dm.step(x1, z1, th1, *self.periods[0], self.dt)
        P = self._propagated(A, P1)
        self.arrival = (np.concatenate([self.X[1], self.theta]), 0.5 * (P + P.T))
        del self.ys[0], self.us[0], self.periods[0]
        # the window's states shifted, the new last one predicted
        xl, zl, _ = self.dm.step(self.X[-1], self.Z[-1], self.theta, *self.periods[-1],
                                 self.dt)
        self.X = np.vstack([self.X[1:], xl])
        self.Z = np.vstack([self.Z[1:], zl])

    def _gauss_newton(self) -> bool:
        """One Gauss-Newton step of the window's least squares (a QP); False if it failed."""
        return self._gauss_newton_step(self._linearise(last_measured=True))

    def _linearise(self, last_measured: bool) -> dict:
        """The window's least squares linearised: its Jacobian and residuals.

        ``last_measured``: whether the newest measurement is in the window; if not (a
        :meth:`prepare`), its residual is left to :meth:`_gauss_newton_step`.
        """
        assert self.X is not None and self.Z is not None and self.arrival is not None
        nx, nth, M = self.nx, self.nth, self.M
        n = (M + 1) * nx + nth
        it = slice(n - nth, n)
        mean, P0 = self.arrival
        L0 = np.linalg.cholesky(np.linalg.inv(P0)).T  # L0' L0 = P0^-1
        rows, res = [], []
        # arrival cost
        J = np.zeros((nx + nth, n))
        J[:, :nx] = L0[:, :nx]
        J[:, it] = L0[:, nx:]
        d0 = np.concatenate([self.X[0], self.theta]) - mean
        d0[self.i_theta] = wrap(d0[self.i_theta])
        rows.append(J)
        res.append(L0 @ d0)
        Z = self.Z.copy()
        h_last = None
        for k in range(M + 1):
            h, H, Z[k] = self.dm.measure(self.X[k], self.Z[k], self.theta, self.us[k])
            J = np.zeros((self.ny, n))
            J[:, k * nx:(k + 1) * nx] = -self.Lr[:, None] * H[:, :nx]
            J[:, it] = -self.Lr[:, None] * H[:, nx:]
            rows.append(J)
            if k < M or last_measured:
                res.append(self.Lr * self._innovation(self.ys[k], h))
            else:
                res.append(None)
                h_last = h
        for k in range(M):
            u0, u1 = self.periods[k]
            xf, _, A = self.dm.step(self.X[k], Z[k], self.theta, u0, u1, self.dt)
            J = np.zeros((nx, n))
            J[:, (k + 1) * nx:(k + 2) * nx] = self.Lq
            J[:, k * nx:(k + 1) * nx] = -self.Lq @ A[:, :nx]
            J[:, it] = -self.Lq @ A[:, nx:]
            rows.append(J)
            res.append(self.Lq @ (self.X[k + 1] - xf))
        J = np.vstack(rows)
        H = J.T @ J
        # the estimate's covariance: the least squares' at the window's last sample
        keep = np.r_[M * nx:(M + 1) * nx, n - nth:n]
        return {"J": J, "res": res, "h_last": h_last, "Z": Z, "H": H,
                "P": np.linalg.inv(H)[np.ix_(keep, keep)]}

    def _gauss_newton_step(self, lin: dict) -> bool:
        """The Gauss-Newton QP of a :meth:`_linearise`; False if it failed."""
        assert self.X is not None
        nx, nth, M = self.nx, self.nth, self.M
        n = (M + 1) * nx + nth
        it = slice(n - nth, n)
        J, res, Z = lin["J"], list(lin["res"]), lin["Z"]
        if lin["h_last"] is not None:  # the newest measurement's residual
            res[1 + M] = self.Lr * self._innovation(self.ys[M], lin["h_last"])
        r = np.concatenate(res)
        lb = np.full(n, -np.inf)
        ub = np.full(n, np.inf)
        lb[it], ub[it] = self.lo - self.theta, self.hi - self.theta
        sol, st = self._qp.named({"h": lin["H"], "g": J.T @ r, "lbx": lb, "ubx": ub})
        d = sol["x"]
        if not st.get("success", False) or not np.all(np.isfinite(d)):
            return False
        self.P = lin["P"]
        self.X = self.X + d[:n - nth].reshape(M + 1, nx)
        self.theta = np.clip(self.theta + d[it], self.lo, self.hi)
        self.Z = Z
        return True


def make_estimator(model: Model, vehicle: Vehicle, options: EstimatorOptions,
                   dt: float) -> Ekf | Mhe:
    """The estimator of ``options.kind`` for ``model`` with the plan's ``vehicle``.

    Parameters
    ----------
    model : Model
        Of the plan's vehicle structure.
    vehicle : Vehicle
        The plan's vehicle (the nominal parameters).
    options : EstimatorOptions
        The estimator and its noise settings.
    dt : float
        The sample time, s.
    """
    cls = Ekf if options.kind == "ekf" else Mhe
    return cls(model, vehicle, options, dt)


def settling(steps: Sequence[Mapping], parameter: str, share: float = SETTLE_SHARE
             ) -> list[dict]:
    """How far the vehicle drives on each ground before the estimate holds within ``share``.

    Parameters
    ----------
    steps : sequence of dict
        Step records with ``s`` (m), ``est_<parameter>`` and ``true_<parameter>`` (the
        plant's value, known in a simulation).
    parameter : str
        The parameter's name.
    share : float
        The relative error that counts as settled.

    Returns
    -------
    list of dict
        One per stretch of constant true value (the start, and every change): ``from_m``
        (where it begins), ``length_m``, ``true``, and ``settled_m``: the distance from its
        start to the first step from which the relative error stays within ``share`` to
        the stretch's end (None if it never does).
    """
    s = np.array([r["s"] for r in steps], float)
    est = np.array([r[f"est_{parameter}"] for r in steps], float)
    true = np.array([r[f"true_{parameter}"] for r in steps], float)
    starts = [0, *(np.flatnonzero(np.diff(true) != 0) + 1)]
    ends = [*starts[1:], len(s)]
    out = []
    for a, b in zip(starts, ends, strict=True):
        bad = np.abs(est[a:b] - true[a]) > share * abs(true[a])
        last_bad = int(np.flatnonzero(bad)[-1]) if bad.any() else -1
        settled = None if last_bad == b - a - 1 else float(s[a + last_bad + 1] - s[a])
        length = float((s[b] if b < len(s) else s[-1]) - s[a])
        out.append({"from_m": float(s[a]), "length_m": length, "true": float(true[a]),
                    "settled_m": settled})
    return out
