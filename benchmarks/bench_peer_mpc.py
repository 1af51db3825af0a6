"""Peer benchmark of the closed loop: do-mpc running our vehicle model beside our MPC.

The disturbed full-size lane change of ``scenarios/cases/mpc_lane_change.toml`` (15 %
heavier plant, a mu0 = 0.45 patch, noise), one closed loop (``ocp.drive.drive``, the same
plant, noise and actuators), three controllers: our converged and rti modes, and do-mpc
5.1.2 (``pip install -e '.[bench]'``) as a do-mpc user would set it up around the same
CasADi model:

- the model in the arc length (do-mpc's "time" is s, its ``t_step`` the window's interval
  length), the states in our window's order, our implicit model form (``Model.implicit``:
  the drivetrain and linear-system unknowns as do-mpc's algebraic states ``_z``, their
  residuals ``set_alg``), the path curvature a time-varying parameter (``_tvp``), set from
  the measured arc length before each step;
- the same horizon (40 intervals of the window's length), orthogonal collocation with
  Radau points of degree 3, one element per interval (as our transcription);
- the same objective: the slip energy over the nominal optimum's per-metre slip over the
  window, the control-rate regularisation, the soft corridor's quadratic penalty on the
  narrowed corridor (do-mpc evaluates the stage cost at each interval's start node, and
  the last node's penalty goes into its terminal cost; ours counts nodes 1..N), the same
  bounds (joint angle and rate, speed, |e_y| at twice the corridor) and the end wheels'
  loads kept non-negative (``set_nl_cons``);
- IPOPT warm-started by do-mpc from its previous solution (do-mpc does not shift it), to
  convergence (tol 1e-6), one core.

Both of ours apply the measurement as it comes (``measurement_gain`` 1), as do-mpc does.
The window near the path's end: ours shrinks the intervals past it (``Mpc.window_grid``);
do-mpc's curvature past the end is 0 (a straight continuation).

do-mpc runs twice: to convergence (``max_iter`` 500), as its examples do, and with our
converged mode's cap of 6 IPOPT iterations a step (a failed step's iterate is applied:
do-mpc has no fallback; "failed" counts them).

Prints per controller the step time's p50 and p99 (the start-up solve left out), mean
IPOPT iterations, the p50 over them (a rough time per iteration), the closed-loop slip
over the clairvoyant optimum, the peak |e_y| and do-mpc's (to convergence) p50 over
this controller's. The goal (issue 36): ours at least 10 times faster per step at the
same closed-loop slip.

Not compared: do-mpc's estimators (its EKF and MHE take an explicit model; our plan model
is a DAE whose algebraic states do-mpc's estimators do not take, and writing one for the
comparison would compare another model).

Run: ``python benchmarks/bench_peer_mpc.py``.
"""

import dataclasses
import os
import time
import warnings

os.environ.setdefault("OMP_NUM_THREADS", "1")

import casadi as ca  # noqa: E402
import numpy as np  # noqa: E402
from bench_peer import end_wheel_loads, spatial_model  # noqa: E402

import atvsteer as atv  # noqa: E402
from atvsteer.closedloop.metrics import tracking_metrics  # noqa: E402
from atvsteer.closedloop.mpc import HARD_BOUND, Mpc, MpcOptions, run_mpc, step_summary  # noqa: E402
from atvsteer.ocp.disturbance import Disturbance  # noqa: E402
from atvsteer.ocp.drive import drive  # noqa: E402
from atvsteer.ocp.solver import run_metrics  # noqa: E402
from atvsteer.ocp.transcription import TERMS  # noqa: E402
from atvsteer.scenarios.mpc_run import load_mpc  # noqa: E402
from atvsteer.scenarios.paper import CASES  # noqa: E402

CASE = CASES / "mpc_lane_change.toml"


def do_mpc_controller(mpc: Mpc, max_iter: int):
    """do-mpc's MPC of our window (module docstring): (controller, its curvature setter).

    ``max_iter``: IPOPT's iteration cap per step.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        import do_mpc
    T, model, pr = mpc.T, mpc.model, mpc.problem
    lay = T.layout
    names = T.states
    dm = do_mpc.model.Model("continuous", "SX")
    st = {n: dm.set_variable("_x", n) for n in names}
    nz, nw = model.nz, len(model.w_names)
    alg = dm.set_variable("_z", "alg", shape=(nz + nw, 1))
    u = dm.set_variable("_u", "steer_rate")
    kap = dm.set_variable("_tvp", "kappa")
    p = ca.DM(model.p_value(pr.vehicle))
    res, alg_eq, rates, y, loads, sdot = spatial_model(model, lay, pr, st, u, alg[:nz],
                                                       alg[nz:], kap, p)
    e_y = st["e_y"]
    for n in names:
        dm.set_rhs(n, rates[n])
    dm.set_alg("res", ca.vertcat(res, alg_eq))
    # the objective: slip over its scale, the soft corridor (Window.extra_cost)
    wt = mpc.P[T.p_layout_index("weights"):][:len(TERMS)]
    assert np.count_nonzero(wt) == 1 and wt[TERMS.index("slip")] > 0, "a slip objective"
    slip = y[model.index("slip_power")] / sdot * mpc.h / mpc.scales[TERMS.index("slip")]
    lim, weight = T.soft_limit, T.soft_weight
    over = ca.fmax(0, e_y - lim) + ca.fmax(0, -e_y - lim)
    share = mpc.h * T.N / pr.path.length  # Window._node_shares of a whole window
    dm.set_expression("stage", slip + weight * share * (over / lim) ** 2)
    dm.set_expression("end", weight * share * (over / lim) ** 2)
    # the end wheels' loads of each track (as our NLP's rows), kept non-negative
    dm.set_expression("neg_loads", -ca.vertcat(*end_wheel_loads(model, pr, loads)))
    dm.setup()
    c = do_mpc.controller.MPC(dm)
    c.settings.n_horizon = T.N
    c.settings.t_step = mpc.h
    c.settings.state_discretization = "collocation"
    c.settings.collocation_type = "radau"
    c.settings.collocation_deg = 3
    c.settings.collocation_ni = 1
    c.settings.store_full_solution = False
    c.settings.nlpsol_opts = {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": 0,
                              "ipopt.tol": mpc.options.tol, "ipopt.max_iter": max_iter}
    c.set_objective(lterm=dm.aux["stage"], mterm=dm.aux["end"])
    # the regularisation: reg L sum_k |dU_k (scaled)|^2 / h
    su = float(lay.scale["steer_rate"])
    c.set_rterm(steer_rate=pr.regularization * pr.path.length / mpc.h / su ** 2)
    o = pr.options
    c.bounds["lower", "_u", "steer_rate"] = -o.rate_max
    c.bounds["upper", "_u", "steer_rate"] = o.rate_max
    c.bounds["lower", "_x", "zeta"] = -o.zeta_max
    c.bounds["upper", "_x", "zeta"] = o.zeta_max
    c.bounds["lower", "_x", "vx"] = 0.2 * pr.speed
    c.bounds["lower", "_x", "e_y"] = -HARD_BOUND * pr.tolerance
    c.bounds["upper", "_x", "e_y"] = HARD_BOUND * pr.tolerance
    c.set_nl_cons("loads", dm.aux["neg_loads"], ub=0.0)
    # our variables' scales (do-mpc's scaling: the NLP's variables over these)
    for n in names:
        c.scaling["_x", n] = float(lay.scale[n])
    c.scaling["_u", "steer_rate"] = su
    c.scaling["_z", "alg"] = np.concatenate([T.z_scale, T.w_scale])
    here = {"s": 0.0}
    tvp = c.get_tvp_template()

    def tvp_fun(_t):
        s_nodes = here["s"] + mpc.h * np.arange(T.N + 1)
        k = np.interp(np.minimum(s_nodes, pr.path.length), pr.path.s, pr.path.kappa)
        k[s_nodes > pr.path.length] = 0.0
        for i in range(T.N + 1):
            tvp["_tvp", i, "kappa"] = k[i]
        return tvp

    c.set_tvp_fun(tvp_fun)
    c.setup()
    return c, here


class PeerMpc(Mpc):
    """Our closed loop's MPC with each window solved by do-mpc (module docstring)."""

    def __init__(self, *args, max_iter: int = 500, **kwargs):
        super().__init__(*args, **kwargs)
        self.peer, self.here = do_mpc_controller(self, max_iter)
        self.started = False

    def plan(self, s0: float, x0: np.ndarray):
        t0 = time.perf_counter()
        x0 = self.estimate(s0, x0)
        self.here["s"] = s0
        if not self.started:  # do-mpc's own start: every node at the start state
            model, pr = self.model, self.problem
            xm = dict(zip(self.lay.states, x0, strict=True))
            xfull = np.array([xm.get(n, 0.0) for n in model.state_names])
            ufix = model.default_inputs(pr.speed, pr.vehicle)
            z = np.asarray(model.z_guess(xfull, ufix, model.p_value(pr.vehicle))).ravel()
            self.peer.x0 = x0
            self.peer.z0 = np.concatenate([z, np.zeros(len(model.w_names))])
            self.peer.set_initial_guess()
        u = np.asarray(self.peer.make_step(x0), float).ravel()
        st = self.peer.solver_stats
        dt = time.perf_counter() - t0
        rec = {"status": str(st.get("return_status")), "iterations": int(st["iter_count"]),
               "solve_s": dt, "feedback_s": dt, "step_s": dt, "violation": 0.0,
               "fallback": False, "recovered": False, "startup": not self.started,
               "failed": not st.get("success", False)}
        self.started = True
        return u, rec


def run_peer(pr, model, nominal, options, truth, disturbance, max_iter):
    """The closed loop of ``run_mpc`` with :class:`PeerMpc`."""
    mpc = PeerMpc(pr, model, nominal, options, max_iter=max_iter)
    policy, columns = mpc.policy()
    plant = disturbance.plant(truth.vehicle, model)
    run = drive(truth, model, policy, options.sample, substeps=1, columns=columns,
                plant=plant, stats={"controller": "do-mpc"})
    sm = step_summary(mpc.steps, options.sample)
    sm["failed"] = int(sum(r["failed"] for r in mpc.steps))
    return run, mpc.steps, sm


def main() -> None:
    job = load_mpc(CASE)
    pr, heavy = job.plan, job.truth
    m = atv.build_model(pr.vehicle)
    nom = atv.solve(pr, job.transcription, model=m)
    dist = job.disturbance or Disturbance()
    ground = dataclasses.replace(heavy, patches=dist.patches)
    clair = atv.solve(ground, job.transcription, model=m)
    s_clair = run_metrics(clair.resim, ground, ground.vehicle.total_weight)["slip"]
    base = MpcOptions(intervals=40, measurement_gain=1.0)
    rows = {}
    for mode in ("converged", "rti"):
        r = run_mpc(pr, m, nom, dataclasses.replace(base, mode=mode), truth=heavy,
                    disturbance=dist)
        rows[f"ours, {mode}"] = (r.summary, tracking_metrics(r.run, heavy))
    for label, cap in (("do-mpc 5.1.2", 500), ("do-mpc, max_iter 6", base.max_iter)):
        run, steps, sm = run_peer(pr, m, nom, dataclasses.replace(base, mode="converged"),
                                  heavy, dist, cap)
        rows[label] = ({**sm, "reached_end": bool(run.success)}, tracking_metrics(run, heavy))
    print(f"disturbed lane change, 40-interval horizon, sample 0.1 s, one core; clairvoyant "
          f"optimum slip {s_clair:.0f} J")
    print(f"{'controller':20s} {'p50 ms':>8s} {'p99 ms':>8s} {'mean iter':>9s} "
          f"{'ms/iter':>7s} {'failed':>6s} {'peak e_y':>8s} {'slip/clairv.':>12s} "
          f"{'peer p50 / this':>15s}")
    peer_p50 = rows["do-mpc 5.1.2"][0]["step_p50_s"]
    for name, (sm, met) in rows.items():
        print(f"{name:20s} {sm['step_p50_s'] * 1e3:8.1f} {sm['step_p99_s'] * 1e3:8.1f} "
              f"{sm['mean_iterations']:9.1f} "
              f"{sm['step_p50_s'] * 1e3 / max(sm['mean_iterations'], 1):7.1f} "
              f"{sm.get('failed', sm['fallbacks']):6d} "
              f"{met['max_abs_e_y_m']:8.4f} {met['slip'] / s_clair:12.3f} "
              f"{peer_p50 / sm['step_p50_s']:15.1f}")


if __name__ == "__main__":
    main()
