"""The real-time iteration on the condensed QP (closedloop.rti).

The window of the full-size lane change (articulated, a 10-interval horizon), linearised
at the shifted plan of an MPC's start-up solve, from a start state pushed 2 cm off it.
The step is checked against the QP it condenses: the linearised NLP (the compiled
Jacobian and Hessian of the whole window, no condensing) must hold at the step, with
the multipliers the step returns, to rounding.
"""

import numpy as np
import pytest
import scipy.sparse as sps
from conftest import lane_change_optimum

from atvsteer.closedloop.mpc import PREPARE_SHIFT, Mpc, MpcOptions, Window, _qp_options
from atvsteer.closedloop.rti import CondensedRti
from atvsteer.ocp.compiled import nlp_options
from atvsteer.ocp.transcription import MultipleShooting


@pytest.fixture(scope="module")
def window():
    """An rti MPC after its start-up solve, and the arguments of the step at s = 0.3 m."""
    pr, _, model, nom = lane_change_optimum(40)
    mpc = Mpc(pr, model, nom, MpcOptions(mode="rti", intervals=10))
    T = mpc.T
    _, rec = mpc.plan(0.0, T.x0_value())
    assert rec["status"] == "Solve_Succeeded"
    s1 = 0.3
    w, _, lam_g = mpc._shifted(s1)
    w = np.asarray(w, float)
    x0 = w[:T.nxo] * T.x_scale
    x0[T.layout.index("e_y")] += 0.02
    P = mpc.window_parameters(s1, x0)
    lbx, ubx = mpc.bounds(s1)
    return mpc, {"x0": w, "p": P, "lbx": lbx, "ubx": ubx, "lbg": T.lbg, "ubg": T.ubg,
                 "lam_g0": lam_g}


def _hard(mpc):
    """The same window without the soft corridor (its NLP is the QP's without slacks)."""
    T = mpc.T
    return Window(MultipleShooting(T.N), mpc.window, mpc.model, T.soft_limit, 0.0)


def _linearised(T, cs, args):
    """(grad f, g, jac g, Lagrangian Hessian, the functions) of the NLP at the start."""
    fns = nlp_options(T, cs)
    w, P = args["x0"], args["p"]
    grad = np.asarray(fns["grad_f"](w, P)[1]).ravel()
    g, J = fns["jac_g"](w, P)
    Hu = fns["hess_lag"](w, P, 1.0, args["lam_g0"]).sparse()
    H = (Hu + Hu.T - sps.diags(Hu.diagonal())).toarray()
    return grad, np.asarray(g).ravel(), J.sparse(), H, fns


def test_the_step_solves_the_qp_it_condenses(window):
    """Primal feasibility, stationarity and complementarity of the full (uncondensed) QP."""
    mpc, args = window
    T = _hard(mpc)
    cs = mpc.T.solvers["compiled"]
    rti = CondensedRti(T, cs.fn, "daqp", _qp_options("daqp"))
    sol = rti(**args)
    assert rti.stats()["success"], rti.stats()
    grad, g0, J, H, fns = _linearised(T, cs, args)
    w0, d = args["x0"], sol["x"] - args["x0"]
    # the QP's Hessian: the Lagrangian's, each interval's reduced block made convex
    for k in range(T.N):
        idx = rti.w_y[k * rti.ny:(k + 1) * rti.ny]
        H[np.ix_(idx, idx)] += rti.last["shift"][k]
    lin = g0 + J @ d
    eq = T.lbg == T.ubg
    assert np.max(np.abs(lin[eq] - T.lbg[eq])) < 1e-10
    assert np.min(lin[~eq] - T.lbg[~eq]) > -1e-10
    x = w0 + d
    assert np.all(x >= args["lbx"] - 1e-10) and np.all(x <= args["ubx"] + 1e-10)
    stat = grad + H @ d + J.T @ sol["lam_g"] + sol["lam_x"]
    assert np.max(np.abs(stat)) < 1e-8 * max(1.0, np.max(np.abs(grad)))
    # complementarity: a multiplier only on an active row or bound (CasADi's signs)
    lam, lx = sol["lam_g"], sol["lam_x"]
    assert np.all(np.abs(lam[~eq][lam[~eq] < -1e-9] * (lin[~eq] - T.lbg[~eq])[lam[~eq] < -1e-9])
                  < 1e-8)
    assert np.all(lam[~eq] <= 1e-9)  # the loads have no upper bound
    lo, hi = lx < -1e-9, lx > 1e-9
    assert np.all(np.abs(x[lo] - args["lbx"][lo]) < 1e-8)
    assert np.all(np.abs(x[hi] - args["ubx"][hi]) < 1e-8)
    # the stage equations' multipliers are recovered, not zero: the next Hessian is exact
    assert np.max(np.abs(lam[rti.g_eq])) > 1e-6
    # the g it returns is the NLP's at the new iterate (the caller's violation check)
    g_new = np.asarray(fns["jac_g"](sol["x"], args["p"])[0]).ravel()
    assert np.max(np.abs(sol["g"] - g_new)) < 1e-10


def test_feedback_from_another_start_is_the_step_from_it(window):
    """Prepared at the predicted start, fed back the measured one: the same step.

    The start state enters the window's NLP linearly (the collocation rows), so the
    linearisation does not depend on it and the affine feedback is exact.
    """
    mpc, args = window
    rti = mpc.solver
    T = mpc.T
    predicted = args["x0"].copy()
    x0 = args["p"][T.p_layout_index("x0"):][:T.nxo]
    direct = dict(args, x0=predicted.copy())
    direct["x0"][:T.nxo] = x0 / T.x_scale
    a = rti(**direct)
    pred_start = predicted[:T.nxo] * T.x_scale
    assert np.max(np.abs(pred_start - x0)) > 0.019  # the start moved by 2 cm
    rti.prepare(predicted, mpc.window_parameters(0.3, pred_start), args["lbx"], args["ubx"],
                args["lbg"], args["ubg"], args["lam_g0"])
    u0 = rti.feedback(x0)
    b = rti.expand()
    # the controls sent at the feedback are the step's first controls
    _, U, _ = T.unpack(b["x"])
    assert np.array_equal(u0, U[0])
    # to the dense QP's rounding (scaled variables of order 1); a wrong affine term would
    # move the step by the 2 cm of the start's change (2e-2 scaled)
    assert np.max(np.abs(a["x"] - b["x"])) < 1e-7
    assert np.max(np.abs(a["g"] - b["g"])) < 1e-7
    assert np.max(np.abs(a["lam_g"] - b["lam_g"])) < 1e-6 * np.max(np.abs(a["lam_g"]))


def test_the_soft_corridor_is_its_overshoot_in_slack_form(window):
    """Pushed out of the narrowed corridor, the step comes back at the penalty's price.

    Its slack is the overshoot of the new iterate (the penalty form's cost), and a
    stiffer penalty brings the plan nearer the limit.
    """
    mpc, args = window
    T = mpc.T
    k = T.layout.index("e_y")
    out = dict(args, p=args["p"].copy())
    i = T.p_layout_index("x0") + k
    out["p"][i] = 1.05 * T.problem.tolerance  # outside the soft limit (0.9 of it)
    peaks = []
    for weight in (1e2, 1e4):
        Tw = Window(MultipleShooting(T.N), mpc.window, mpc.model, T.soft_limit, weight)
        rti = CondensedRti(Tw, T.solvers["compiled"].fn, "daqp", _qp_options("daqp"))
        sol = rti(**out)
        assert rti.stats()["success"]
        X, _, _ = Tw.unpack(sol["x"])
        e = np.abs(X[1:, k])
        over = np.maximum(e / T.soft_limit - 1, 0)
        assert rti.stats()["slack"] == pytest.approx(over.max(), rel=1e-6, abs=1e-9)
        peaks.append(over.max())
    assert peaks[0] > 0 and peaks[1] < peaks[0]


def test_the_block_solves_are_the_dense_ones(window):
    mpc, args = window
    rti = mpc.solver
    rti.prepare(args["x0"], args["p"], args["lbx"], args["ubx"], args["lbg"], args["ubg"],
                args["lam_g0"])
    inv = rti._prep["inv"]
    assert type(inv).block_diagonal
    rng = np.random.default_rng(0)
    b = rng.normal(size=(inv.EV.shape[0], inv.EV.shape[1], 3))
    assert np.allclose(inv.solve(b), np.linalg.solve(inv.EV, b), rtol=1e-9, atol=1e-11)
    assert np.allclose(inv.solve_transposed(b),
                       np.linalg.solve(inv.EV.transpose(0, 2, 1), b), rtol=1e-9, atol=1e-11)


def test_an_infeasible_qp_says_so(window):
    mpc, args = window
    T = mpc.T
    bad = dict(args, lbx=args["lbx"].copy(), ubx=args["ubx"].copy())
    j = T.nb + T.layout.index("vx")  # node 1 at a standstill: no control reaches it
    bad["lbx"][j] = bad["ubx"][j] = 0.0
    rti = mpc.solver
    rti(**bad)
    st = rti.stats()
    assert not st["success"] and st["return_status"].startswith("QP failed"), st


def test_rti_steps_of_the_mpc_are_prepared_ahead(window):
    """Every step after the first is fed back on a window prepared at the last one."""
    mpc, _ = window
    mpc = Mpc(mpc.problem, mpc.model, mpc.nominal, mpc.options)
    x = mpc.T.x0_value()
    s, recs = 0.0, []
    for _ in range(4):
        _, rec = mpc.plan(s, x)
        recs.append((s, rec))
        s += mpc.problem.speed * mpc.options.sample
    assert recs[0][1]["startup"]
    ahead = 0
    for s, r in recs[1:]:
        assert not r["fallback"] and r["status"] == "Maximum_Iterations_Exceeded", r
        assert r["feedback_s"] <= r["step_s"] and r["prepare_s"] > 0
        # the window starts where the last plan predicted the vehicle, near where it is
        assert abs(r["window_s"] - s) <= PREPARE_SHIFT * mpc.h
        ahead += r["window_s"] != s
    assert ahead == len(recs) - 1


def test_the_working_set_solves_the_full_qp(window):
    """The QP on its working set of rows is the QP on all of them (module docstring).

    With no margin at all the set starts empty, and the rows the first solution violates
    are added until none is: the same step as the full QP's, with fewer rows.
    """
    mpc, args = window
    T, cs = mpc.T, mpc.T.solvers["compiled"]
    full = CondensedRti(T, cs.fn, "daqp", _qp_options("daqp"), working_margin=None)
    a = full(**args)
    assert full.stats()["qp_rows"] == full.n_rows + 2 * full.ns
    for margin, repeated in ((0.05, False), (0.0, True)):
        rti = CondensedRti(T, cs.fn, "daqp", _qp_options("daqp"), working_margin=margin)
        b = rti(**args)
        st = rti.stats()
        assert st["success"] and st["qp_rows"] < full.n_rows / 4, st
        assert (st["qp_solves"] > 1) == repeated, st
        assert np.max(np.abs(a["x"] - b["x"])) < 1e-8
        assert np.max(np.abs(a["lam_g"] - b["lam_g"])) < 1e-6 * np.max(np.abs(a["lam_g"]))


def test_a_step_far_off_its_constraints_is_iterated_on(window, monkeypatch):
    """A step over RTI_VIOLATION gets further real-time iterations, not a full solve.

    The controls applied are those sent at the feedback; the plan continued from is the
    repaired one, nearer feasible than the first step.
    """
    import atvsteer.closedloop.mpc as mpc_module
    mpc, _ = window
    mpc = Mpc(mpc.problem, mpc.model, mpc.nominal, mpc.options)
    x = mpc.T.x0_value()
    mpc.plan(0.0, x)
    s = mpc.problem.speed * mpc.options.sample
    x = x.copy()
    x[mpc.T.layout.index("e_y")] += 0.03
    sent = []
    feedback = mpc.solver.feedback
    monkeypatch.setattr(mpc.solver, "feedback", lambda x0: sent.append(feedback(x0)) or sent[-1])
    monkeypatch.setattr(mpc_module, "RTI_VIOLATION", 1e-9)
    u, rec = mpc.plan(s, x)
    assert rec["status"].startswith(("iterated", "recovered")), rec
    assert rec["recovered"] or rec["iterations"] == len(sent)
    assert len(sent) > 1 and np.array_equal(u, sent[0])
    assert not rec["fallback"]
