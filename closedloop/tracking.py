"""Closed-loop tracking of an optimal steering profile: an LQR scheduled along the path.

An optimal solution (:func:`ocp.solver.solve`) is a profile: the states and controls
of the layout (:mod:`ocp.layouts`) at the nodes of the path's arc length s. Played
back against time (open loop) it holds only on the terrain the optimiser assumed. A
tracking controller closes the loop around it:

    u(s) = u*(s) - K(s) (x - x*(s)),

with s the front CG's arc length on the path (the profile is scheduled by where the
vehicle is, not by the clock), x the layout's states in the path's Frenet frame
(e_y, e_psi, the body-frame velocities, the joint's angle and rate, the skid-steering
actuator dv) and u the steering control (``steer_rate`` or ``dv_rate``; any other
control, e.g. a free bias, follows the profile). K(s) is python-control's ``lqr`` of the
path-error dynamics in time, linearised about the profile at every node (frozen-time
LQR, interpolated linearly in s between nodes), with Bryson's weights: the corridor
half-width for e_y, :data:`E_PSI_SCALE` for e_psi, the layout's scales for the other
states, the control bound for the control (:class:`LqrWeights` multiplies them).

:func:`track` drives one vehicle (the *truth*, which may differ from the vehicle the
optimiser assumed) with each strategy of :data:`STRATEGIES`: the open-loop profile in
time, the profile with the LQR, and the pure-pursuit baseline.

Planning margin: a profile that is optimal in a corridor rides its edge wherever the
corridor is active, so that any tracking error at all leaves it. The profile to track
is therefore planned in a corridor narrowed by a margin (constraint tightening, as in
robust MPC; ``[track] margin`` of a scenario) and the runs are judged on the full one.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from atvsteer.dynamics.interrupt import interruptible
from atvsteer.dynamics.model import Model
from atvsteer.dynamics.pathframe import model_state, path_frame_rates
from atvsteer.dynamics.simulate import SimResult, simulate_zoh
from atvsteer.ocp.baseline import PurePursuit, run_baseline
from atvsteer.ocp.drive import Actuated, drive, wrap
from atvsteer.ocp.layouts import Layout, layout_for
from atvsteer.ocp.problem import Problem, open_loop_only
from atvsteer.ocp.solver import OcpResult

from .metrics import tracking_metrics

if TYPE_CHECKING:
    from atvsteer.ocp.disturbance import Disturbance, Plant
    from atvsteer.ocp.options import SolveOptions
    from atvsteer.ocp.transcription import MultipleShooting

    from .estimation import EstimatorOptions
    from .mpc import MpcOptions, MpcSetup

__all__ = ["LqrWeights", "Reference", "reference_from", "track", "run_lqr", "run_open_loop",
           "plan_and_track", "TrackResult", "STRATEGIES", "E_PSI_SCALE",
           "ALL_STRATEGIES", "MPC_METRICS"]

#: The strategies compared by :func:`track`.
STRATEGIES = ("open_loop", "lqr", "pure_pursuit")
#: With the model-predictive one (:mod:`closedloop.mpc`), when it is set up.
ALL_STRATEGIES = (*STRATEGIES, "mpc")
#: The step figures of an mpc run added to its metrics (:func:`closedloop.mpc.step_summary`).
MPC_METRICS = ("step_p50_s", "step_p99_s", "step_max_s", "step_p99_over_sample",
               "feedback_p50_s", "feedback_p99_s", "fallbacks", "recovered",
               "mean_iterations")

#: Heading error that weighs as much as a lateral offset of the corridor half-width, rad.
E_PSI_SCALE = 0.05


@dataclasses.dataclass(frozen=True)
class LqrWeights:
    """Weights of the tracking LQR, each multiplying Bryson's rule (see module docstring).

    Attributes
    ----------
    e_y, e_psi : float
        On the lateral offset and the heading error.
    motion : float
        On each other state (velocities, joint, actuator).
    control : float
        On the steering control.
    dt : float
        Control period, s.
    """

    e_y: float = 1.0
    e_psi: float = 1.0
    motion: float = 0.01
    control: float = 1.0
    dt: float = 0.05

    def __post_init__(self):
        for f in dataclasses.fields(self):
            val = getattr(self, f.name)
            if not (isinstance(val, (int, float)) and math.isfinite(val) and val > 0):
                raise ValueError(f"{f.name} = {val!r}: must be a finite number > 0")


@dataclasses.dataclass
class Reference:
    """An optimal profile on the path, with the LQR gains scheduled along it.

    Plain arrays (it pickles, as a study worker receives it).

    Attributes
    ----------
    layout : str
    s : ndarray
        Node arc lengths, m (N + 1).
    t : ndarray
        Node times of the profile, s.
    states : tuple of str
        The layout's states without ``t`` (the LQR's state).
    X : ndarray
        Profile states at the nodes, (N + 1, len(states)).
    controls : tuple of str
    U : ndarray
        Controls of each interval, (N, len(controls)).
    steer : str
        The control the LQR acts on.
    gains : ndarray
        K at each node, (N + 1, len(states)).
    lqr_failed : int
        Nodes where ``lqr`` failed (their gain is the nearest node's).
    weights : LqrWeights
    """

    layout: str
    s: np.ndarray
    t: np.ndarray
    states: tuple
    X: np.ndarray
    controls: tuple
    U: np.ndarray
    steer: str
    gains: np.ndarray
    lqr_failed: int
    weights: LqrWeights

    def at(self, s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(x*(s), u*(s), K(s)): states and gain interpolated, controls of the interval."""
        s = min(max(s, self.s[0]), self.s[-1])
        k = min(int(np.searchsorted(self.s, s, side="right")) - 1, len(self.U) - 1)
        a = (s - self.s[k]) / (self.s[k + 1] - self.s[k])
        x = (1 - a) * self.X[k] + a * self.X[k + 1]
        K = (1 - a) * self.gains[k] + a * self.gains[k + 1]
        return x, self.U[k], K


def _error_dynamics(model: Model, layout: Layout):
    """``f(x, u, ufix, p, kappa, pose) -> (A, B)``: Jacobians of the path-error dynamics.

    In time; ``pose`` is the path's (x, y, heading) at the point, which the model reads on
    ground that is not level (:func:`~atvsteer.dynamics.pathframe.model_state`).
    """
    names = layout.spec.lqr_states(layout)
    key = ("tracking", layout.name, names, layout.controls)
    if key in model.cache:
        return model.cache[key]
    x = ca.MX.sym("x", len(names))
    u = ca.MX.sym("u", len(layout.controls))
    ufix = ca.MX.sym("ufix", model.nu)
    p = ca.MX.sym("p", len(model.param_names))
    kap = ca.MX.sym("kappa")
    pose = ca.MX.sym("pose", 3)
    st = {n: x[k] for k, n in enumerate(names)}
    ct = {n: u[k] for k, n in enumerate(layout.controls)}
    uin = ca.vertcat(*layout.model_inputs(model, ca.vertsplit(ufix), st.__getitem__,
                                          ct.__getitem__))
    xm = model_state(model.state_names, st,
                     None if model.vehicle.ground.is_level else (pose[0], pose[1], pose[2]))
    xdot = model.closed(xm, uin, p)[0]
    f, _ = path_frame_rates(names, st, {n: xdot[model.state_names.index(n)]
                                        for n in layout.model_states},
                            {a: ct[c] for a, c in layout.actuators.items()}, kap)
    fn = ca.Function("error_dynamics", [x, u, ufix, p, kap, pose],
                     [ca.jacobian(f, x), ca.jacobian(f, u)])
    model.cache[key] = fn
    return fn


def reference_from(result: OcpResult, problem: Problem, model: Model,
                   weights: LqrWeights = LqrWeights()) -> Reference:
    """The profile of an optimal ``result`` of ``problem`` and its LQR gains.

    ``result`` is an :class:`~ocp.solver.OcpResult` (its node columns are used).
    """
    import control  # heavy: imported where it is used

    open_loop_only(problem, "tracking")
    lay = layout_for(problem, model)
    names = lay.spec.lqr_states(lay)
    c = result.columns
    s = np.asarray(c["s"], float)
    X = np.column_stack([c[n] for n in names])
    U = np.column_stack([c[f"u_{n}"] for n in lay.controls])[:-1]
    steer = lay.steer
    j = lay.controls.index(steer)
    fn = _error_dynamics(model, lay)
    ufix = model.default_inputs(problem.speed, problem.vehicle)
    p = model.p_value(problem.vehicle)
    kappa = problem.path.curvature(s)
    poses = np.column_stack(problem.path.pose(s))
    scale = {n: lay.scale[n] for n in names}
    scale["e_y"], scale["e_psi"] = problem.tolerance, E_PSI_SCALE
    w = {"e_y": weights.e_y, "e_psi": weights.e_psi}
    Q = np.diag([w.get(n, weights.motion) / scale[n] ** 2 for n in names])
    R = np.array([[weights.control / lay.upper[steer] ** 2]])
    gains = np.full((len(s), len(names)), np.nan)
    for k in range(len(s)):
        A, B = (np.array(a, float) for a in fn(X[k], U[min(k, len(U) - 1)], ufix, p,
                                                kappa[k], poses[k]))
        try:
            K, _, _ = control.lqr(A, B[:, [j]], Q, R)
            gains[k] = np.asarray(K).ravel()
        except Exception:  # noqa: BLE001 - python-control raises several kinds here
            continue
    ok = np.flatnonzero(np.all(np.isfinite(gains), axis=1))
    if not len(ok):
        raise ValueError("the LQR failed at every node of the profile (not stabilisable)")
    failed = len(s) - len(ok)
    for k in range(len(s)):
        if not np.all(np.isfinite(gains[k])):
            gains[k] = gains[ok[np.argmin(np.abs(ok - k))]]
    return Reference(problem.layout_name, s, np.asarray(c["t"], float), names, X,
                     lay.controls, U, steer, gains, failed, weights)


def run_open_loop(problem: Problem, model: Model, ref: Reference,
                  p: np.ndarray | None = None, plant: Plant | None = None) -> SimResult:
    """The profile's controls played back in time on the vehicle ``p`` (default: problem's).

    The actuator states ramp as in the profile (first-order hold); the fixed inputs
    (mean track speed, biases) are the problem's. Path columns added. With a ``plant``
    (a disturbance, :mod:`ocp.disturbance`) the playback runs in the sampled-data loop
    of :func:`ocp.drive.drive` (periods of the LQR's ``dt``, each holding the profile's
    inputs at its start time, the last ones after the profile's end), so that terrain
    patches act where the vehicle is.
    """
    lay = layout_for(problem, model)
    ufix = model.default_inputs(problem.speed, problem.vehicle)
    p = model.p_value(problem.vehicle) if p is None else np.asarray(p, float)

    def inputs(k, kx):
        st = dict(zip(ref.states, ref.X[kx], strict=True))
        ct = dict(zip(ref.controls, ref.U[k], strict=True))
        return lay.model_inputs(model, ufix, st.__getitem__, ct.__getitem__)

    N = len(ref.U)
    u0 = np.array([inputs(k, k) for k in range(N)], float)
    u1 = np.array([inputs(k, k + 1) for k in range(N)], float)
    if plant is not None:
        dt = ref.weights.dt

        def policy(obs):
            def at(t):
                k = min(int(np.searchsorted(ref.t, t, side="right")) - 1, N - 1)
                a = min(max((t - ref.t[k]) / (ref.t[k + 1] - ref.t[k]), 0.0), 1.0)
                return u0[k] + a * (u1[k] - u0[k])
            return at(obs.t), at(obs.t + dt)

        return drive(problem, model, policy, dt, p=p, plant=plant,
                     stats={"controller": "open_loop"})
    x0 = np.zeros(model.nx)
    ix = {n: k for k, n in enumerate(model.state_names)}
    X0, Y0, th0 = problem.path.pose(0.0)
    st0 = dict(zip(ref.states, ref.X[0], strict=True))
    for n in model.state_names:
        if n in st0:
            x0[ix[n]] = st0[n]
    x0[ix["X"]], x0[ix["Y"]] = problem.path.to_cartesian(0.0, st0["e_y"])
    x0[ix["theta"]] = th0 + st0["e_psi"]
    res = simulate_zoh(model, np.diff(ref.t), u0, x0, p, method="idas", substeps=3,
                       warn=False, inputs_end=u1)
    s_hint = np.interp(res.t, ref.t, ref.s)
    res.columns["s_path"], res.columns["e_y"] = problem.path.to_frenet(
        res["x_front"], res["y_front"], s_hint=s_hint)
    reached = bool(res.success and res.columns["s_path"][-1] >= problem.path.length - 0.05)
    if res.success and not reached:
        res.stats["message"] = (f"the profile ended {problem.path.length - res['s_path'][-1]:.3g}"
                                " m before the end of the path")
    res.success = reached
    return res


@interruptible()
def run_lqr(problem: Problem, model: Model, ref: Reference, p: np.ndarray | None = None,
            substeps: int = 1, plant: Plant | None = None) -> SimResult:
    """Drive the path with the profile and the LQR (:func:`ocp.drive.drive`).

    ``p``: the vehicle driven (default: the problem's); ``plant``: a disturbance bound to
    it (:mod:`ocp.disturbance`). The steering control is clipped to the problem's bounds
    (and dv to +-dv_max).
    """
    lay = layout_for(problem, model)
    ufix = model.default_inputs(problem.speed, problem.vehicle)
    dt = ref.weights.dt
    j = ref.controls.index(ref.steer)
    lo, hi = lay.lower[ref.steer], lay.upper[ref.steer]
    act = Actuated(lay, model, ufix, dt, substeps)
    i_psi = ref.states.index("e_psi")

    def policy(obs):
        xs, us, K = ref.at(obs.s)
        cur = {"e_y": obs.e_y, "e_psi": obs.e_psi, **act.acts, **obs.state}
        x = np.array([cur[n] for n in ref.states])
        dx = x - xs
        dx[i_psi] = wrap(dx[i_psi])
        u = us.copy()
        u[j] = float(np.clip(us[j] - K @ dx, lo, hi))
        return act.apply(dict(zip(ref.states, x, strict=True)), u)

    return drive(problem, model, policy, dt, p=p, substeps=substeps,
                 stats={"controller": "lqr", "weights": dataclasses.asdict(ref.weights),
                        "lqr_failed_nodes": ref.lqr_failed}, columns=act.columns, plant=plant)


def track(problem: Problem, model: Model, ref: Reference,
          controller: PurePursuit = PurePursuit(),
          strategies: Sequence[str] | None = None, *,
          disturbance: Disturbance | None = None, mpc: MpcSetup | None = None) -> dict:
    """Each strategy driving the vehicle of ``problem`` along its path.

    ``problem`` is the vehicle as it is (the *truth*): the profile's path and structure,
    with other parameter values or another speed than the optimiser assumed; its
    corridor judges the runs. ``disturbance`` (:class:`~ocp.disturbance.Disturbance`)
    acts on the plant of every strategy alike. ``mpc`` (:class:`~closedloop.mpc.MpcSetup`)
    adds the model-predictive strategy ``mpc``. ``strategies``: default
    :data:`STRATEGIES`, and ``mpc`` when ``mpc`` is given. Returns strategy ->
    (SimResult, metrics); the mpc metrics add its step-time figures.
    """
    if strategies is None:
        strategies = STRATEGIES + (("mpc",) if mpc is not None else ())
    if problem.layout_name != ref.layout or abs(problem.path.length - ref.s[-1]) > 1e-6:
        raise ValueError(f"the profile is for the {ref.layout} layout on a path of "
                         f"{ref.s[-1]:.6g} m, not the {problem.layout_name} one on "
                         f"{problem.path.length:.6g} m")
    p = model.p_value(problem.vehicle)
    out = {}
    for name in strategies:
        extra = {}
        # a plant of its own for each strategy: each sees the same noise from the seed
        plant = None if disturbance is None or disturbance.empty else \
            disturbance.plant(problem.vehicle, model)
        if name == "open_loop":
            run = run_open_loop(problem, model, ref, p, plant=plant)
        elif name == "lqr":
            run = run_lqr(problem, model, ref, p, plant=plant)
        elif name == "pure_pursuit":
            run = run_baseline(problem, model, controller, p=p, plant=plant)
        elif name == "mpc" and mpc is not None:
            from .mpc import run_mpc

            r = run_mpc(mpc.plan, model, mpc.nominal, mpc.options, truth=problem,
                        disturbance=disturbance, estimator=mpc.estimator)
            run = r.run
            extra = {k: r.summary[k] for k in MPC_METRICS if k in r.summary}
        else:
            raise ValueError(f"strategy {name!r}: allowed are {', '.join(ALL_STRATEGIES)}"
                             + ("" if mpc is not None or name != "mpc" else
                                " (mpc needs an MpcSetup)"))
        out[name] = (run, {**tracking_metrics(run, problem), **extra})
    return out


@dataclasses.dataclass
class TrackResult:
    """An optimal profile planned, tracked by each strategy on the truth.

    Attributes
    ----------
    optimal : OcpResult
        The planning solve (in the narrowed corridor).
    reference : Reference or None
        The profile and its gains (None if the solve failed).
    runs : dict
        Strategy -> (SimResult, metrics) on the truth (empty if the solve failed).
    """

    optimal: OcpResult
    reference: Reference | None
    runs: dict


@interruptible()
def plan_and_track(plan: Problem, truth: Problem,
                   transcription: MultipleShooting | None = None,
                   options: SolveOptions | None = None, *,
                   weights: LqrWeights = LqrWeights(), model: Model | None = None,
                   progress: Callable[[str], object] | None = None,
                   disturbance: Disturbance | None = None,
                   mpc: MpcOptions | None = None,
                   estimator: EstimatorOptions | None = None) -> TrackResult:
    """Solve ``plan`` (the optimiser's assumptions), then track the profile on ``truth``.

    ``options``: the :class:`~ocp.options.SolveOptions` of the solve (its controller is
    also the pure-pursuit strategy of the tracking). A failed solve is returned as it
    is, with no reference and no runs: a profile that is no solution is not tracked.
    ``disturbance`` acts on every strategy's plant; ``mpc`` (:class:`~closedloop.mpc.MpcOptions`)
    adds the model-predictive strategy, planned on ``plan``'s vehicle in ``truth``'s
    corridor and started from the profile, with ``estimator``'s online estimate
    (:class:`~closedloop.mpc.Mpc`) if given.
    """
    from atvsteer.dynamics.model import build_model
    from atvsteer.ocp.options import SolveOptions
    from atvsteer.ocp.solver import solve

    say = progress or (lambda stage: None)
    options = options or SolveOptions()
    controller = options.controller
    model = model or build_model(plan.vehicle)
    res = solve(plan, transcription, options, model=model, progress=progress)
    if not res.success:
        return TrackResult(res, None, {})
    say("LQR gains along the profile")
    ref = reference_from(res, plan, model, weights)
    setup = None
    if mpc is not None:
        from .mpc import MpcSetup

        setup = MpcSetup(dataclasses.replace(plan, tolerance=truth.tolerance), res, mpc,
                         estimator)
    say("tracking on the truth: open loop, LQR, pure pursuit" + (", MPC" if mpc else ""))
    return TrackResult(res, ref, track(truth, model, ref, controller, disturbance=disturbance,
                                       mpc=setup))
