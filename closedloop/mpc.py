"""Nonlinear model-predictive steering: the layout's spatial OCP on a receding horizon.

Every ``sample`` seconds the controller measures the vehicle (its pose in the path's
Frenet frame, its body velocities, the joint and the actuator states), solves the
problem's optimal control problem over the next ``horizon`` metres of the path
(:class:`MpcOptions`), and applies the first interval's controls for one sample to the
plant, the sampled-data loop of :func:`ocp.drive.drive` (the project's simulator). The
window's NLP is the problem's own transcription (:class:`~ocp.transcription.MultipleShooting`,
the same compiled stage code, the same objective terms and bounds), built once: the
start state and the window's curvature are NLP parameters, set at every sample.

- **Start of each solve**: the previous solution shifted by the distance driven
  (states, controls, stage points and multipliers), the time state restarted at 0; the
  first sample starts from the nominal optimum over the whole path (:func:`ocp.solver.solve`).
- **Modes**: ``converged`` runs IPOPT (its warm-start settings for a changed problem,
  :data:`~ocp.strategies.WARM_OPTIONS`) to ``tol`` with at most ``max_iter``
  iterations; ``rti`` makes one SQP iteration per sample with the exact Hessian of the
  Lagrangian, the real-time iteration of Diehl et al. (2005), on the QP condensed to
  the controls (:mod:`closedloop.rti`, solved by the ``qp`` solver CasADi ships, DAQP by
  default), in its two phases: the window of the next sample is prepared (linearised
  and condensed) right after this sample's controls are out, at the arc length this
  sample's plan predicts for the next, and the next measurement is fed back on it.
- **A failed step** (the solver reports failure, or its answer violates a constraint
  by more than :data:`STEP_VIOLATION`) applies the previous plan's controls at the
  current arc length and says so in the step record; the loop never stops on it.
- **Soft corridor**: the window keeps the corridor narrowed by ``margin`` as a soft
  limit (a quadratic penalty beyond it, :class:`Window`; in the rti mode's QP in slack
  form) and :data:`HARD_BOUND` times the corridor as a hard bound: a vehicle pushed to
  the edge still has a feasible plan.
- **Assumptions**: the objective terms are divided by the nominal optimum's terms over
  the whole path times horizon / path length (one fixed scaling for every window);
  node 0 and the first interval's states have no bounds (the measured state may lie
  outside them; node 0 is the measurement); its controls keep theirs.
- **Shrinking horizon**: a window that reaches past the path's end ends at it (its
  intervals beyond shrink to nothing, :meth:`Mpc.window_grid`), with the problem's own
  end condition there (free, or on the path: e_y = e_psi = 0), so the controller solves
  the rest of the user's problem instead of a path continued past its end.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from atvsteer.dynamics.model import Model
from atvsteer.dynamics.simulate import SimResult
from atvsteer.ocp.disturbance import Disturbance, noise_of
from atvsteer.ocp.drive import Actuated, drive, wrap
from atvsteer.ocp.path import Path
from atvsteer.ocp.problem import Problem, open_loop_only
from atvsteer.ocp.solver import OcpResult, guess_from_simulation, run_metrics, stage_code
from atvsteer.ocp.strategies import make_solver, violation
from atvsteer.ocp.transcription import TERMS, MultipleShooting, Transcribed

from .rti import quiet_qp_options as _qp_options

if TYPE_CHECKING:
    from atvsteer.ocp.options import SolveOptions

    from .estimation import EstimatorOptions

__all__ = ["MpcOptions", "Mpc", "MpcRun", "MpcSetup", "MpcResult", "run_mpc", "plan_and_mpc",
           "step_summary", "estimator_summary", "Window", "window_problem",
           "default_horizon", "check_horizon", "vehicle_length", "MODES", "STEP_VIOLATION",
           "RTI_VIOLATION", "RTI_RECOVERY", "END_SHARE", "PREPARE_SHIFT"]

#: The modes of :class:`MpcOptions`.
MODES = ("converged", "rti")
#: The window's hard bound on |e_y|, in corridor half-widths (the corridor is soft).
HARD_BOUND = 2.0
#: Largest constraint violation of a step's answer that is still applied (the stage
#: equations scaled, bounds in physical units). A step at its iteration cap is applied
#: if it is this close to feasible: a plan one iteration from converged is a better
#: control than the previous sample's plan.
STEP_VIOLATION = 1e-2
#: The same for an rti step, whose iterate is one Newton step from feasible (measured on
#: the full-size lane change: 4e-6 to 9e-4). A step over it is iterated on
#: (:data:`RTI_RECOVERY`), and solved to convergence where that fails or the QP failed
#: ("recovered").
RTI_VIOLATION = 1e-2
#: Further real-time iterations on the same window for a step that landed more than
#: :data:`RTI_VIOLATION` off its constraints, before a solve to convergence.
RTI_RECOVERY = 3
#: How far (a share of an interval) the vehicle may be from where the rti mode prepared
#: its window (the last plan's prediction) for the prepared window to be used: beyond
#: it, the window is prepared anew at the measured arc length.
PREPARE_SHIFT = 0.05
#: Length of a window's interval past the path's end, as a share of its length (a
#: shrinking horizon: :meth:`Mpc.window_grid`).
END_SHARE = 1e-3
#: The last applied plan: (s0, X, U, V, lam_x, lam_g).
_Plan = tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]
#: IPOPT statuses whose answer a converged-mode step applies (an iteration cap leaves a
#: feasible-enough iterate, which the violation check then judges).
_APPLIED = ("Solve_Succeeded", "Solved_To_Acceptable_Level", "Maximum_Iterations_Exceeded",
            "Maximum_WallTime_Exceeded")


@dataclasses.dataclass(frozen=True)
class MpcOptions:
    """Settings of the model-predictive controller (module docstring).

    Attributes
    ----------
    mode : {"converged", "rti"}
    sample : float
        Sample time, s: the controls are held (actuator states ramped) over one sample.
    intervals : int
        Shooting intervals of the horizon.
    horizon : float
        Preview along the path, m; 0: :func:`default_horizon`.
    max_iter : int
        Iteration cap of a converged-mode step.
    tol : float
        IPOPT's tolerance in converged mode.
    margin : float
        Share of the corridor half-width the plan keeps free, in [0, 0.5]: the soft
        corridor's limit (:class:`Window`).
    corridor_weight : float
        Weight of the soft corridor's penalty (the objective terms are about 1 over a
        window).
    measurement_gain : float
        In (0, 1]: how much of a measured state the window starts from. 1: the
        measurement as it is. Below 1, a fixed-gain observer: each measured quantity
        that can carry noise (:data:`~ocp.disturbance.NOISE_KEYS`) starts the window at
        ``x_pred + gain (x_measured - x_pred)``, ``x_pred`` the previous plan's state at
        the current arc length (its prediction of where the vehicle is now). For white
        noise a gain g passes g / (2 - g) of its variance (1/3 at the default 0.5) and
        lags by (1 - g) / g samples (one). Measured on the full-size lane change
        (``benchmarks/bench_mpc_slip.py``, converged mode, 2026-12-15): on the plant 15 %
        heavier with a mu0 = 0.45 patch and noise (e_y 5 mm, e_psi 2 mrad) the slip over
        the clairvoyant optimum fell from 1.149-1.199 to 1.083-1.095 over three noise
        seeds, and without noise it stayed at 1.06 (1.060 at gain 1, 1.059 at 0.5): the
        plan's prediction is close enough that the lag costs nothing there.
    qp : str
        The QP solver of the rti mode (a CasADi ``conic`` plugin), for the dense QP in
        the controls' steps (:mod:`closedloop.rti`). Default DAQP (a dual active-set method for
        dense QPs). Measured on the full-size lane change (a 40-interval horizon, the
        QP of one step with the soft corridor: 80 variables, 1,525 rows, 2026-12-18):
        DAQP 1.2-4.5 ms a QP, a feedback p99 of 8.6-9.2 ms; qpOASES 0.6-1.5 ms a QP but
        a feedback p99 of 23 ms (and it prints its licence banner whenever it is built);
        PIQP 34 ms a QP.
    """

    mode: str = "converged"
    sample: float = 0.1
    intervals: int = 40
    horizon: float = 0.0
    max_iter: int = 6
    tol: float = 1e-6
    margin: float = 0.1
    corridor_weight: float = 1e2
    qp: str = "daqp"
    measurement_gain: float = 0.5

    def __post_init__(self):
        if self.mode not in MODES:
            raise ValueError(f"mode = {self.mode!r}: allowed are {', '.join(MODES)}")
        if not (isinstance(self.sample, (int, float)) and 0.005 <= self.sample <= 1.0):
            raise ValueError(f"sample = {self.sample!r}: must lie in [0.005, 1] s")
        if not (isinstance(self.intervals, int) and 4 <= self.intervals <= 400):
            raise ValueError(f"intervals = {self.intervals!r}: an integer in [4, 400]")
        if not (isinstance(self.horizon, (int, float)) and math.isfinite(self.horizon)
                and self.horizon >= 0):
            raise ValueError(f"horizon = {self.horizon!r}: a length >= 0 m (0: the default)")
        if not (isinstance(self.max_iter, int) and 1 <= self.max_iter <= 500):
            raise ValueError(f"max_iter = {self.max_iter!r}: an integer in [1, 500]")
        if not (isinstance(self.tol, (int, float)) and 1e-12 <= self.tol <= 1e-2):
            raise ValueError(f"tol = {self.tol!r}: must lie in [1e-12, 1e-2]")
        if not (isinstance(self.margin, (int, float)) and 0 <= self.margin <= 0.5):
            raise ValueError(f"margin = {self.margin!r}: must lie in [0, 0.5]")
        if not (isinstance(self.corridor_weight, (int, float)) and
                0 < self.corridor_weight <= 1e8):
            raise ValueError(f"corridor_weight = {self.corridor_weight!r}: must lie in "
                             "(0, 1e8]")
        if not (isinstance(self.measurement_gain, (int, float))
                and 0 < self.measurement_gain <= 1):
            raise ValueError(f"measurement_gain = {self.measurement_gain!r}: must lie in "
                             "(0, 1]")
        if not ca.has_conic(self.qp):
            raise ValueError(f"qp = {self.qp!r}: not a QP solver of this CasADi")


def vehicle_length(vehicle) -> float:
    """Length of the vehicle's track contacts, front of the front to back of the rear, m."""
    units = vehicle.units
    if len(units) == 1:
        return vehicle.unit(units[0]).contact_length
    L = vehicle.unit(units[0]).contact_length / 2
    for j in vehicle.joint_names:  # the joints' spans, front to rear (the same sums as before)
        L = L + vehicle.joint_params(j).front_to_joint + vehicle.joint_params(j).joint_to_rear
    return L + vehicle.unit(units[-1]).contact_length / 2


def check_horizon(options: MpcOptions, path_length: float) -> None:
    """Refuse an explicit ``horizon`` longer than the path (``path_length``, m).

    Every window would then preview past the path's end, where its intervals shrink to
    nothing (:meth:`Mpc.window_grid`): the controller would plan on a few metres only and
    the key would not do what it says. Raises ValueError naming ``horizon``.
    """
    if options.horizon > path_length:
        raise ValueError(f"horizon = {options.horizon:g} m: longer than the path "
                         f"({path_length:.4g} m); at most the path's length (0: the default)")


def default_horizon(problem: Problem) -> float:
    """The default preview, m: two vehicle lengths or two seconds at V0, whichever is longer.

    An assumption (the issue asks for about two vehicle lengths per second of speed):
    at the full-size 2 m/s, 18.7 m (9.4 s of driving); the scale model at 0.5 m/s,
    1.8 m.
    """
    return max(2.0 * vehicle_length(problem.vehicle), 2.0 * problem.speed)


def window_problem(problem: Problem, horizon: float, hard: float | None = None) -> Problem:
    """The problem of one window: ``horizon`` metres, free end, the corridor's hard bound.

    Its path is an arc of the problem's largest curvature (which sets the scale of the
    yaw rate, as on the whole path); the curvature the NLP sees is a parameter, set per
    window from the problem's path. The hard bound on |e_y| is ``hard`` (m), by default
    :data:`HARD_BOUND` times the corridor (at most half the smallest radius, where the
    Frenet frame holds), the corridor itself then being the soft limit of :class:`Window`.
    """
    kmax = float(np.max(np.abs(problem.path.kappa)))
    s = np.linspace(0.0, horizon, 201)
    path = Path.from_curvature(s, np.full_like(s, kmax), description={"kind": "window"})
    if hard is None:
        hard = HARD_BOUND * problem.tolerance
        if kmax > 0:
            hard = min(hard, 0.5 / kmax)
    return dataclasses.replace(problem, path=path, terminal="free", tolerance=hard)


class Window(Transcribed):
    """The window's NLP: the problem's transcription plus a soft corridor.

    The cost ``weight * sum_k (max(0, |e_y,k| - limit) / limit)^2`` over the nodes k >= 1:
    zero inside the narrowed corridor, growing quadratically outside it, so that a
    vehicle pushed out of the corridor (a low-friction patch, a model error) is steered
    back by a feasible plan instead of an infeasible one (the soft constraints of
    practical MPC).
    """

    def __init__(self, tr: MultipleShooting, problem: Problem, model: Model, limit: float,
                 weight: float):
        self.soft_limit, self.soft_weight = limit, weight
        super().__init__(tr, problem, model)

    def extra_cost(self, W, hrow):
        """The soft-corridor penalty (class docstring); none at weight 0.

        Node k >= 1 counts with the length of the interval that ends there over the
        window's mean interval: 1 on a whole window; near the path's end, where the
        window's intervals past it shrink to nothing (:meth:`Mpc.window_grid`), the
        nodes there (all at the end) count as little as their intervals are long, not
        as many times as there are of them.
        """
        if not self.soft_weight:
            return 0
        Xk, _, _, xN = self.variable_parts(W)
        k = self.layout.index("e_y")
        e = ca.horzcat(Xk[k, 1:], xN[k]) * float(self.x_scale[k])
        lim = self.soft_limit
        over = ca.fmax(0, e - lim) + ca.fmax(0, -e - lim)
        return self.soft_weight * ca.sum2(self._node_shares(hrow) * (over / lim) ** 2)

    def soft_corridor(self) -> tuple[str, float] | None:
        """The soft corridor: (the state it limits, its limit in physical units)."""
        return ("e_y", self.soft_limit) if self.soft_weight else None

    def soft_weights(self, h):
        """Each node k >= 1's weight in the soft corridor's cost, from the interval lengths."""
        return self.soft_weight * self._node_shares(h)

    def _node_shares(self, h):
        """Each node k >= 1's interval length over the window's mean interval."""
        return h * (self.N / self.problem.path.length)


class Mpc:
    """The receding-horizon controller of one problem (module docstring).

    Parameters
    ----------
    problem : Problem
        What the controller assumes (its vehicle is the plan model) and its path.
    model : Model
        Of the problem's vehicle structure.
    nominal : OcpResult
        The optimum over the whole path (its re-simulation starts the first window, its
        terms scale the objective).
    options : MpcOptions
    compile : bool
        Compiled stage derivatives (:mod:`ocp.compiled`), as the solve uses them.
    estimator : EstimatorOptions, optional
        An online estimator (:mod:`closedloop.estimation`): each window starts from its
        estimate of the state, and plans on its estimate of the parameters (every
        interval of the window: the ground ahead is taken to be the ground under the
        vehicle), and :attr:`MpcOptions.measurement_gain` is not used. Without it the
        window starts from the measurement (or the fixed-gain observer's blend) and
        plans on the problem's vehicle.
    """

    def __init__(self, problem: Problem, model: Model, nominal: OcpResult,
                 options: MpcOptions = MpcOptions(), compile: bool = True,
                 estimator: EstimatorOptions | None = None):
        if nominal.resim is None:
            raise ValueError("the nominal optimum has no re-simulation to start from")
        open_loop_only(problem, "mpc")
        self.problem, self.model, self.options = problem, model, options
        self.nominal = nominal
        o = options
        check_horizon(o, problem.path.length)
        self.horizon = o.horizon or default_horizon(problem)
        limit = problem.tolerance * (1 - o.margin)
        # the narrowed corridor soft, twice the corridor hard (in both modes: the rti
        # mode's QP has the soft corridor in slack form, closedloop.rti)
        self.window = window_problem(problem, self.horizon)
        t0 = time.perf_counter()
        self.T = T = Window(MultipleShooting(o.intervals), self.window, model, limit,
                            o.corridor_weight)
        cs, self.stage_code = stage_code(T, "ipopt", compile)
        self.lay = T.layout
        # objective: the nominal optimum's terms per metre over the window
        nm = run_metrics(nominal.resim, problem, problem.vehicle.total_weight)
        share = self.horizon / problem.path.length
        self.scales = np.array([max(abs(nm[t]) * share, 1e-9) for t in TERMS])
        self.P = T.parameters(self.scales)
        self.i_x0, self.i_kap = T.p_layout_index("x0"), T.p_layout_index("kap")
        self.i_h = T.p_layout_index("h")
        self.h = self.horizon / o.intervals
        #: the states a measurement's noise reaches (MpcOptions.measurement_gain)
        reached = noise_of(problem.vehicle.structure)
        self.noisy = [k for k, n in enumerate(T.layout.states) if n in reached]
        #: where an interval's stage points lie, as shares of its length
        self.loc = np.concatenate([(sub + T.c) / T.ms for sub in range(T.ms)])
        # bounds: node 0 and interval 0's stage points start where the vehicle is (the
        # measured state may lie outside the state bounds); its controls keep theirs
        self.lbx, self.ubx = T.lbx.copy(), T.ubx.copy()
        keep = slice(T.nxo, T.nxo + T.nuc)
        lu, uu = self.lbx[keep].copy(), self.ubx[keep].copy()
        self.lbx[:T.nb], self.ubx[:T.nb] = -np.inf, np.inf
        self.lbx[keep], self.ubx[keep] = lu, uu
        #: the converged mode's solver, and the rti mode's for a step whose QP failed
        self.recovery = make_solver(T, "ipopt", "neighbour", {"ipopt.max_iter": o.max_iter,
                                                               "ipopt.tol": o.tol}, cs)
        self.solver = self.recovery if o.mode == "converged" else self._rti_solver(cs)
        self.first = make_solver(T, "ipopt", False, {"ipopt.max_iter": 200,
                                                      "ipopt.tol": o.tol}, cs)
        self.build_s = time.perf_counter() - t0
        # (s0, X, U, V, lam_x, lam_g) of the last applied plan
        self.prev: _Plan | None = None
        # where the next converged-mode step starts: the last step's iterate where it was
        # not applied (None: the plan's)
        self.warm: _Plan | None = None
        #: the rti mode's prepared next step (:meth:`_prepare`)
        self._prepared: dict | None = None
        self.steps: list[dict] = []
        #: the online estimator (None: the measurement, or the fixed-gain observer)
        self.estimator = None
        #: the parameters the window plans on (None: the problem's vehicle's)
        self.theta: np.ndarray | None = None
        if estimator is not None:
            from .estimation import make_estimator

            self.estimator = make_estimator(model, problem.vehicle, estimator, o.sample)
            #: where the estimated parameters sit in the window's NLP parameters, (N, k)
            self.i_theta = (T.p_layout_index("p") + len(model.param_names)
                            * np.arange(T.N)[:, None] + np.asarray(self.estimator.dm.idx))

    def _rti_solver(self, cs):
        """The rti mode's one SQP iteration on the condensed QP (:mod:`closedloop.rti`)."""
        from atvsteer.ocp.compiled import stage_derivatives

        from .rti import CondensedRti

        qp = self.options.qp
        return CondensedRti(self.T, cs.fn if cs is not None else stage_derivatives(self.T),
                            qp, _qp_options(qp))

    # --- one sample -----------------------------------------------------------------
    def state_vector(self, e_y: float, e_psi: float, state: dict, actuators: dict):
        """The window's start state (layout order) from measured values; time 0."""
        cur = {"e_y": e_y, "e_psi": e_psi, "t": 0.0, **actuators, **state}
        return np.array([cur[n] for n in self.lay.states], float)

    def estimate(self, s0: float, x0: np.ndarray) -> np.ndarray:
        """The window's start from the measured state ``x0`` (layout order) at ``s0``.

        The measurement itself, or with :attr:`MpcOptions.measurement_gain` below 1 and a
        previous plan, its noisy quantities pulled towards that plan's prediction.
        """
        gain = self.options.measurement_gain
        if gain >= 1 or self.prev is None or self.estimator is not None:
            return x0
        sp, X = self.prev[0], self.prev[1]
        pred = _shift_rows(X, (s0 - sp) / self.h)[0]
        x = np.array(x0, float)
        k = self.noisy
        x[k] = pred[k] + gain * (x[k] - pred[k])
        return x

    def _shifted(self, s0: float):
        """The previous plan (or iterate, :meth:`_solve_step`) shifted to ``s0``.

        Returns (w, lam_x, lam_g).
        """
        T = self.T
        assert self.prev is not None, "no plan to shift"
        sp, X, U, V, lx, lg = self.warm if self.warm is not None else self.prev
        q = (s0 - sp) / self.h
        N = T.N
        Xn = _shift_rows(X, q)
        Un = _shift_rows(U, q)
        Vn = _shift_rows(V.reshape(N, -1), q).reshape(V.shape)
        it = self.lay.index("t")
        t0 = Xn[0, it]
        Xn[:, it] -= t0
        Vn[:, :, it] -= t0
        m = int(round(q))
        return T.pack(Xn, Un, Vn), _shift_lam_x(T, lx, m), _shift_lam_g(T, lg, m)

    def window_parameters(self, s0: float, x0: np.ndarray) -> np.ndarray:
        """The NLP parameters of the window from ``s0`` with start state ``x0``."""
        T = self.T
        P = self.P.copy()
        P[self.i_x0:self.i_x0 + T.nxo] = x0
        h, s_pts = self.window_grid(s0)
        P[self.i_h:self.i_h + T.N] = h
        kap = T.path_values(self.problem.path, s_pts - 1e-9 * self.horizon)
        P[self.i_kap:self.i_kap + kap.size] = kap
        if self.theta is not None:  # the estimate, on every interval of the window
            P[self.i_theta] = self.theta
        return P

    def plan(self, s0: float, x0: np.ndarray) -> tuple[np.ndarray, dict]:
        """Solve the window starting at arc length ``s0`` in state ``x0``.

        Returns the controls to apply (layout order) and the step record: ``status``,
        ``iterations``, ``solve_s`` (the solver call), ``feedback_s`` (from the
        measurement to the controls: start, parameters, solve, checks; in the rti mode
        the QP and its first controls), ``step_s`` (the whole step, with the rti mode's
        preparation of the next one), ``violation``, ``fallback`` (whether the previous
        plan's controls were applied instead). The rti mode's record has ``prepare_s``
        (after the controls are out: the step's expansion, its check and repair, and the
        preparation of the next step), ``qp_rows`` (the QP's working set,
        :mod:`closedloop.rti`) and ``window_s`` (where the window starts: the arc length
        predicted at the last step, :meth:`_prepare`, or ``s0``).
        """
        t_step = time.perf_counter()
        x0 = self.estimate(s0, x0)
        if self.options.mode == "rti" and self.prev is not None:
            u, rec = self._rti_step(s0, x0, t_step)
        else:
            u, rec = self._solve_step(s0, x0)
            rec["feedback_s"] = time.perf_counter() - t_step
            if self.options.mode == "rti":  # the start-up: the first rti step prepared
                t1 = time.perf_counter()
                self._prepared = (self._prepare(self._predicted_s(), None)
                                  if not rec["fallback"] else None)
                rec["prepare_s"] = time.perf_counter() - t1
        rec["step_s"] = time.perf_counter() - t_step
        return u, rec

    def _solve_step(self, s0: float, x0: np.ndarray) -> tuple[np.ndarray, dict]:
        """A step solved by IPOPT: the start-up, and every converged-mode step."""
        T = self.T
        P = self.window_parameters(s0, x0)
        lbx, ubx = self.bounds(s0)
        if self.prev is None:
            assert self.nominal.resim is not None, "the nominal plan has no re-simulation"
            w0 = guess_from_simulation(T, self.nominal.resim, path=self.problem.path, s0=s0)
            S, args = self.first, dict[str, np.ndarray]()
            first = True
        else:
            w0, lx, lg = self._shifted(s0)
            S, args = self.solver, {"lam_x0": lx, "lam_g0": lg}
            first = False
        w0 = np.asarray(w0, float).copy()
        w0[:T.nxo] = x0 / T.x_scale  # node 0 at the measured state
        sol, rec = self._solve(S, w0, P, args, lbx, ubx)
        ok = rec["status"] in _APPLIED and rec["violation"] <= STEP_VIOLATION
        rec.update({"recovered": False, "startup": first})
        u = self._apply(s0, sol if ok else None, rec)
        # a step not applied still moved towards the window's optimum: the next step
        # starts from its iterate (its controls are not applied: the plan's are), so that
        # iterations add up over samples instead of starting over from an older plan
        self.warm = None
        if not ok and not first and np.all(np.isfinite(np.asarray(sol["x"], float))):
            X, U, V = T.unpack(sol["x"])
            self.warm = (s0, X, U, V, np.asarray(sol["lam_x"]).ravel(),
                         np.asarray(sol["lam_g"]).ravel())
        return u, rec

    def _rti_step(self, s0: float, x0: np.ndarray, t_step: float) -> tuple[np.ndarray, dict]:
        """A real-time iteration: the prepared window's feedback, the next one prepared.

        See :mod:`closedloop.rti`.

        The window prepared at the last step starts where that step's plan put the
        vehicle one sample later. If the vehicle is farther than :data:`PREPARE_SHIFT`
        of an interval from there (or nothing is prepared: after a fallback), the window
        is prepared now, at ``s0``, inside the feedback. The measured state starts the
        window where it was prepared: an approximation of at most that distance.

        The controls go out when the QP is solved (the feedback); where it failed, the
        last plan's controls here do (a fallback). The step is then expanded and
        checked: a step that landed more than :data:`RTI_VIOLATION` off its constraints
        is iterated on (up to :data:`RTI_RECOVERY` further real-time iterations on the
        same window, within the sample), and solved to convergence by IPOPT only where
        that fails or the QP failed ("recovered"); either way the plan continued from
        at the next sample is the repaired one, and the controls applied are those sent.
        """
        T, rti = self.T, self.solver
        prep = self._prepared
        if prep is None or abs(prep["s0"] - s0) > PREPARE_SHIFT * self.h:
            prep = self._prepare(s0, x0)
        sw = prep["s0"]
        t0 = time.perf_counter()
        u_fb = rti.feedback(x0)
        u_out = u_fb if u_fb is not None else self._held(sw)
        t_fb = time.perf_counter()
        sol = rti.expand()
        st = rti.stats()
        rec = {"status": st["return_status"], "iterations": 1,
               "solve_s": time.perf_counter() - t0,
               "violation": violation(T, sol["x"], sol["g"], prep["lbx"], prep["ubx"]),
               "recovered": False, "startup": False, "window_s": sw,
               "qp_rows": st["qp_rows"], "feedback_s": t_fb - t_step}
        ok = st["success"] and rec["violation"] <= RTI_VIOLATION
        P = prep["P"].copy()
        P[self.i_x0:self.i_x0 + T.nxo] = x0
        more = 0
        while not ok and st["success"] and more < RTI_RECOVERY:
            # further real-time iterations on the window, from the step's iterate
            t1 = time.perf_counter()
            sol = rti(sol["x"], P, prep["lbx"], prep["ubx"], T.lbg, T.ubg,
                      lam_g0=sol["lam_g"])
            st = rti.stats()
            more += 1
            rec.update({"status": f"iterated: {st['return_status']}",
                        "iterations": 1 + more,
                        "solve_s": rec["solve_s"] + time.perf_counter() - t1,
                        "violation": violation(T, sol["x"], sol["g"], prep["lbx"],
                                               prep["ubx"])})
            ok = st["success"] and rec["violation"] <= RTI_VIOLATION
        if not ok:
            # solved to convergence instead, and says so
            w0 = prep["w"].copy()
            w0[:T.nxo] = x0 / T.x_scale
            sol, again = self._solve(self.recovery, w0, P, prep["args"], prep["lbx"],
                                     prep["ubx"])
            ok = again["status"] in _APPLIED and again["violation"] <= STEP_VIOLATION
            rec.update({"status": f"recovered: {again['status']}",
                        "solve_s": rec["solve_s"] + again["solve_s"],
                        "iterations": rec["iterations"] + again["iterations"],
                        "violation": again["violation"], "recovered": True})
        self._apply(sw, sol if ok else None, rec)  # the plan continued from
        rec["fallback"] = u_fb is None
        # the preparation of the next step, from this plan's prediction one sample on
        t1 = time.perf_counter()
        self._prepared = self._prepare(self._predicted_s(), None) if ok else None
        rec["prepare_s"] = time.perf_counter() - t1
        return np.asarray(u_out, float), rec

    def _predicted_s(self) -> float:
        """Where the last plan puts the vehicle one sample on, m (its time state)."""
        assert self.prev is not None, "no plan"
        sp, X = self.prev[0], self.prev[1]
        h, _ = self.window_grid(sp)
        s_nodes = sp + np.concatenate([[0.0], np.cumsum(h)])
        t = X[:, self.lay.index("t")] - X[0, self.lay.index("t")]
        return float(np.interp(self.options.sample, t, s_nodes))

    def _prepare(self, s0: float, x0: np.ndarray | None) -> dict:
        """Prepare the rti step of the window from ``s0``: the shifted plan, linearised.

        ``x0``: the window's start state; None: the shifted plan's own (the prediction).
        """
        T = self.T
        w0, lx, lg = self._shifted(s0)
        w0 = np.asarray(w0, float).copy()
        if x0 is not None:
            w0[:T.nxo] = x0 / T.x_scale
        P = self.window_parameters(s0, w0[:T.nxo] * T.x_scale)
        lbx, ubx = self.bounds(s0)
        self.solver.prepare(w0, P, lbx, ubx, T.lbg, T.ubg, lg)
        return {"s0": s0, "w": w0, "P": P, "lbx": lbx, "ubx": ubx,
                "args": {"lam_x0": lx, "lam_g0": lg}}

    def _apply(self, s0: float, sol: dict | None, rec: dict) -> np.ndarray:
        """The controls to apply, and the plan kept for the next step.

        The new plan's first controls (the plan kept), or, with no new plan (``sol``
        None: a fallback), the last plan's at ``s0``.
        """
        T = self.T
        rec["fallback"] = sol is None
        if sol is not None:
            X, U, V = T.unpack(sol["x"])
            self.prev = (s0, X, U, V, np.asarray(sol["lam_x"]).ravel(),
                         np.asarray(sol["lam_g"]).ravel())
            return np.asarray(U[0], float)
        return self._held(s0)

    def _held(self, s0: float) -> np.ndarray:
        """The last plan's controls at ``s0`` (a fallback's), or the nominal optimum's."""
        if self.prev is not None:
            sp, _, U, _, _, _ = self.prev
            return np.asarray(U[min(max(int((s0 - sp) / self.h), 0), self.T.N - 1)], float)
        c = self.nominal.columns  # no plan at all yet: the nominal optimum's controls here
        return np.array([np.interp(s0, c["s"], c[f"u_{n}"]) for n in self.lay.controls])

    def window_grid(self, s0: float) -> tuple[np.ndarray, np.ndarray]:
        """The window's interval lengths (m) and its stage points' arc lengths from ``s0``.

        A shrinking horizon at the path's end: the window's intervals are ``horizon /
        intervals`` long up to the end of the path, the one across it ends there, and
        those beyond it shrink to :data:`END_SHARE` of that length (their terms, their
        travel and their time vanish), so that near its end the window solves the rest
        of the problem, with the problem's own end condition, not a path continued
        past it.
        """
        L, N = self.problem.path.length, self.T.N
        ends = np.minimum(s0 + self.h * np.arange(N + 1), L)
        h = np.maximum(np.diff(ends), END_SHARE * self.h)
        start = s0 + np.concatenate([[0.0], np.cumsum(h)[:-1]])
        return h, start[:, None] + h[:, None] * self.loc[None, :]

    def bounds(self, s0: float) -> tuple[np.ndarray, np.ndarray]:
        """The window's variable bounds from ``s0``: the problem's end condition on x_N.

        Where the window reaches the path's end and the problem ends ``on_path``, the
        last node (at the end, :meth:`window_grid`) has e_y = e_psi = 0.
        """
        if self.problem.terminal != "on_path" or s0 + self.horizon < self.problem.path.length:
            return self.lbx, self.ubx
        T = self.T
        lbx, ubx = self.lbx.copy(), self.ubx.copy()
        for name in ("e_y", "e_psi"):
            k = T.N * T.nb + self.lay.index(name)
            lbx[k] = ubx[k] = 0.0
        return lbx, ubx

    def _solve(self, S, w0, P, args, lbx, ubx) -> tuple[dict, dict]:
        """One solver call on the window: (solution, its record).

        The record: ``status``, ``iterations``, ``solve_s`` and ``violation``.
        """
        T = self.T
        t0 = time.perf_counter()
        sol = S(x0=w0, p=P, lbx=lbx, ubx=ubx, lbg=T.lbg, ubg=T.ubg, **args)
        solve_s = time.perf_counter() - t0
        st = S.stats()
        return sol, {"status": str(st.get("return_status", "unknown")),
                     "iterations": int(st.get("iter_count", -1)), "solve_s": solve_s,
                     "violation": violation(T, sol["x"], sol["g"], lbx, ubx)}

    # --- the loop ---------------------------------------------------------------------
    def policy(self):
        """The policy of :func:`ocp.drive.drive`, and its columns hook."""
        lay, model, pr = self.lay, self.model, self.problem
        ufix = model.default_inputs(pr.speed, pr.vehicle)
        act = Actuated(lay, model, ufix, self.options.sample)
        last: list = [None, None, ufix.copy()]  # the last period's inputs, the inputs now

        def policy(obs):
            est = {}
            if self.estimator is None:
                e_y, e_psi, state = obs.e_y, obs.e_psi, obs.state
            else:
                y = np.concatenate([obs.x, obs.outputs])
                xh, self.theta, est = self.estimator.update(y, *last)
                e_y, e_psi = self._path_errors(obs.s, xh)
                state = dict(zip(model.state_names, xh, strict=True))
            x0 = self.state_vector(e_y, e_psi, state, act.acts)
            u, rec = self.plan(obs.s, x0)
            u0, u1 = act.apply(dict(zip(lay.states, x0, strict=True)), u)
            last[:] = [u0, u1, u1]
            if self.estimator is not None:
                # from the measurement to the controls: the estimator's update too; its
                # preparation of the next one (the prediction over the period the
                # controls just started) after them
                rec["feedback_s"] += est["estimator_s"]
                t1 = time.perf_counter()
                self.estimator.prepare(*last)
                est["estimator_prepare_s"] = time.perf_counter() - t1
                rec["step_s"] += est["estimator_s"] + est["estimator_prepare_s"]
            self.steps.append({"t": obs.t, "s": obs.s, "e_y_measured": obs.e_y, **rec,
                               **est})
            return u0, u1

        return policy, act.columns

    def _path_errors(self, s: float, x: np.ndarray) -> tuple[float, float]:
        """(e_y, e_psi) of the model state ``x`` near arc length ``s`` (m) on the path."""
        names = self.model.state_names
        X, Y, th = (x[names.index(n)] for n in ("X", "Y", "theta"))
        s_arr, e_arr = self.problem.path.to_frenet(X, Y, s_hint=s)
        heading = float(self.problem.path.pose(float(s_arr[0]))[2])
        return float(e_arr[0]), wrap(float(th - heading))

    @property
    def measured_outputs(self) -> tuple[str, ...]:
        """The model outputs the controller reads besides the states (its estimator's)."""
        if self.estimator is None:
            return ()
        return self.estimator.dm.outputs


def _shift_rows(A: np.ndarray, q: float) -> np.ndarray:
    """Rows of ``A`` at positions k + q (linear in between, the end rows held)."""
    n = len(A)
    pos = np.clip(np.arange(n) + q, 0, n - 1)
    i = np.minimum(np.floor(pos).astype(int), n - 2) if n > 1 else np.zeros(n, int)
    a = (pos - i)[:, None] if n > 1 else np.zeros((n, 1))
    return A[i] * (1 - a) + A[np.minimum(i + 1, n - 1)] * a


def _shift_lam_x(T, lam, m: int) -> np.ndarray:
    """Bound multipliers shifted ``m`` intervals towards the start (the last repeated)."""
    N, nb = T.N, T.nb
    blocks = lam[:N * nb].reshape(N, nb)
    idx = np.clip(np.arange(N) + m, 0, N - 1)
    return np.concatenate([blocks[idx].ravel(), lam[N * nb:]])


def _shift_lam_g(T, lam, m: int) -> np.ndarray:
    """Constraint multipliers shifted ``m`` intervals (interval 0's start rows kept)."""
    idx = np.clip(np.arange(T.N) + m, 0, T.N - 1)
    out = np.array(lam, float)
    for block, rows in T.constraint_rows().items():
        if block != "init":
            out[rows] = lam[rows[idx]]
    return out


@dataclasses.dataclass(frozen=True)
class MpcSetup:
    """What a model-predictive strategy needs besides the plant (it pickles).

    Attributes
    ----------
    plan : Problem
        The controller's problem: its vehicle is the plan model, its corridor the one
        the MPC narrows by ``options.margin``.
    nominal : OcpResult
        The optimum over the whole path (start of the first window, objective scaling).
    options : MpcOptions
    estimator : EstimatorOptions, optional
        The online estimator (:class:`Mpc`).
    """

    plan: Problem
    nominal: OcpResult
    options: MpcOptions = MpcOptions()
    estimator: EstimatorOptions | None = None


@dataclasses.dataclass
class MpcRun:
    """A closed-loop run under model-predictive steering.

    Attributes
    ----------
    run : SimResult
        The plant's run, with the path columns (``s_path``, ``e_y``).
    steps : list of dict
        One record per sample (:meth:`Mpc.plan`, with ``t``, ``s`` and the measured
        ``e_y``).
    summary : dict
        Options, horizon, build time, step-time percentiles, fallbacks, iterations.
    """

    run: SimResult
    steps: list
    summary: dict

    @property
    def success(self) -> bool:
        """Whether the plant reached the end of the path."""
        return bool(self.run.success)


def step_summary(steps: list, sample: float) -> dict:
    """Step-time percentiles (s and over the sample time), fallbacks and iterations.

    The percentiles are over the steps after the start-up solve (the first, from the
    nominal optimum with a cold solver, which a vehicle makes before it is under way);
    ``startup_s`` is that one's time.
    """
    if not steps:
        return {"steps": 0}
    run = [r for r in steps if not r.get("startup")] or steps
    ts = np.array([r["step_s"] for r in run])
    fb = np.array([r["feedback_s"] for r in run])
    it = np.array([r["iterations"] for r in steps])
    return {"steps": len(steps), "startup_s": float(steps[0]["step_s"]),
            "step_p50_s": float(np.percentile(ts, 50)),
            "step_p99_s": float(np.percentile(ts, 99)), "step_max_s": float(ts.max()),
            "step_p99_over_sample": float(np.percentile(ts, 99) / sample),
            "feedback_p50_s": float(np.percentile(fb, 50)),
            "feedback_p99_s": float(np.percentile(fb, 99)),
            "fallbacks": int(sum(r["fallback"] for r in steps)),
            "recovered": int(sum(r["recovered"] for r in steps)),
            "iterated": int(sum(str(r["status"]).startswith("iterated") for r in steps)),
            "mean_iterations": float(it.mean()), "max_iterations": int(it.max())}


def run_mpc(problem: Problem, model: Model, nominal: OcpResult,
            options: MpcOptions = MpcOptions(), truth: Problem | None = None,
            disturbance: Disturbance | None = None, compile: bool = True,
            estimator: EstimatorOptions | None = None) -> MpcRun:
    """Drive ``truth`` (default: ``problem``) under MPC planned on ``problem``.

    ``disturbance`` acts on the plant (:mod:`ocp.disturbance`): patches, speed factor,
    measurement noise. ``estimator``: the online estimator of :class:`Mpc` (the plant
    then measures the sprockets' speeds and forces for it). The first sample of a step
    in time is t = 0 at the path's start.
    """
    truth = truth or problem
    mpc = Mpc(problem, model, nominal, options, compile, estimator)
    policy, columns = mpc.policy()
    plant = (disturbance or Disturbance()).plant(truth.vehicle, model)
    run = drive(truth, model, policy, options.sample, substeps=1, columns=columns,
                plant=plant, stats={"controller": "mpc", "mode": options.mode},
                outputs=mpc.measured_outputs)
    if mpc.estimator is not None:  # the plant's values beside the estimates (simulation)
        for rec in mpc.steps:
            p_true = plant.p_at(rec["s"])
            for n, i in zip(mpc.estimator.parameters, mpc.estimator.dm.idx, strict=True):
                rec[f"true_{n}"] = float(p_true[i])
    summary = {"mode": options.mode, "options": dataclasses.asdict(options),
               "horizon_m": mpc.horizon, "build_s": mpc.build_s,
               "stage_code": mpc.stage_code.get("status"),
               "reached_end": bool(run.success), "message": run.stats.get("message"),
               **step_summary(mpc.steps, options.sample),
               **estimator_summary(mpc.steps, estimator)}
    return MpcRun(run, mpc.steps, summary)


def estimator_summary(steps: list, estimator: EstimatorOptions | None) -> dict:
    """The estimator's settings, its step-time percentiles and its fallbacks (none: {}).

    Parameters
    ----------
    steps : list of dict
        The MPC's step records (:meth:`Mpc.plan`, with the estimator's).
    estimator : EstimatorOptions or None
        The estimator's settings.
    """
    if estimator is None or not steps:
        return {}
    from .estimation import settling

    ts = np.array([r["estimator_s"] for r in steps])
    tp = np.array([r["estimator_prepare_s"] for r in steps])
    return {"estimator": {**dataclasses.asdict(estimator),
                          "parameters": list(estimator.parameters)},
            "estimator_p50_s": float(np.percentile(ts, 50)),
            "estimator_p99_s": float(np.percentile(ts, 99)),
            "estimator_prepare_p99_s": float(np.percentile(tp, 99)),
            "estimator_fallbacks": int(sum(r["estimator_fallback"] for r in steps)),
            **({"settling_m": {n: settling(steps, n) for n in estimator.parameters}}
               if steps and all(f"true_{n}" in steps[0] for n in estimator.parameters)
               else {})}


@dataclasses.dataclass
class MpcResult:
    """The nominal optimum and the closed loop under MPC (what ``atvsteer mpc`` writes).

    Attributes
    ----------
    optimal : OcpResult
        The optimum over the whole path on the plan model (the MPC's start and scale).
    mpc : MpcRun or None
        The closed-loop run on the truth (None if the nominal solve failed).
    metrics : dict
        :func:`closedloop.tracking.tracking_metrics` of the run on the truth's corridor, with
        ``slip_over_nominal`` (its slip energy over the nominal optimum's re-simulated
        one).
    """

    optimal: OcpResult
    mpc: MpcRun | None
    metrics: dict

    @property
    def driven(self) -> MpcRun:
        """The closed-loop run; ValueError if the nominal solve failed and there is none."""
        if self.mpc is None:
            raise ValueError("the nominal solve failed: there is no MPC run")
        return self.mpc


def plan_and_mpc(plan: Problem, truth: Problem | None = None,
                 transcription: MultipleShooting | None = None,
                 options: SolveOptions | None = None, mpc: MpcOptions = MpcOptions(), *,
                 disturbance: Disturbance | None = None, model: Model | None = None,
                 progress: Callable[[str], object] | None = None,
                 estimator: EstimatorOptions | None = None) -> MpcResult:
    """Solve ``plan`` over the whole path, then drive ``truth`` under MPC from that optimum.

    ``options``: the :class:`~ocp.options.SolveOptions` of the nominal solve;
    ``estimator``: :func:`run_mpc`'s. A failed nominal solve is returned as it is, with
    no run.
    """
    from atvsteer.dynamics.model import build_model
    from atvsteer.ocp.solver import solve

    from .metrics import tracking_metrics

    say = progress or (lambda stage: None)
    truth = truth or plan
    model = model or build_model(plan.vehicle)
    res = solve(plan, transcription, options, model=model, progress=progress)
    if not res.success:
        return MpcResult(res, None, {})
    say(f"MPC ({mpc.mode}) driving the path, a solve every {mpc.sample:g} s")
    run = run_mpc(plan, model, res, mpc, truth=truth, disturbance=disturbance,
                  estimator=estimator)
    met = tracking_metrics(run.run, truth)
    assert res.resim is not None, "a successful solve has its re-simulation"
    nom = run_metrics(res.resim, plan, plan.vehicle.total_weight)
    met["slip_over_nominal"] = met["slip"] / nom["slip"] if nom["slip"] > 0 else math.nan
    return MpcResult(res, run, met)
