"""Peer benchmark: the same lane change written as a rockit user would, beside ours.

The full-size articulated lane change (3.5 m over 30 m at 2 m/s, minimal slip energy,
corridor 0.1 m, N = 100 intervals, no control-rate regularisation on either side so
that the NLPs are the same): rockit (``pip install -e '.[bench]'``: rockit-meco) with
direct collocation (Radau, degree 3) in the arc length, the model's implicit form
(``Model.implicit``: the drivetrain unknowns and the linear system's unknowns as
algebraic variables, their residuals as algebraic equations), the same bounds, start,
corridor at the collocation points, road-wheel loads, objective scaling and initial
guess (the pure-pursuit run), against ``ocp.solve`` uncompiled and compiled, in one
process. Prints build, solve, iterations and their ratios.

How the guess is set in rockit: rockit 0.6.7's ``set_initial`` with a numeric array
fails on a missing import, and its symbolic path grows as N^2, so the guess is written
directly into the transcribed problem's ``Opti`` variables (states at the nodes and at
the collocation points, algebraics at the collocation points, controls), one
``opti.set_initial`` per interval: the fastest way, and the same numbers our NLP starts
from.

Run: ``python benchmarks/bench_peer.py [N]`` (default 100).
"""

import os
import sys
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import casadi as ca  # noqa: E402
import numpy as np  # noqa: E402

from atvsteer.dynamics import build_model, vehicle_from_preset  # noqa: E402
from atvsteer.ocp.baseline import run_baseline  # noqa: E402
from atvsteer.ocp.path import lane_change  # noqa: E402
from atvsteer.ocp.problem import Problem  # noqa: E402
from atvsteer.ocp.solver import guess_from_simulation, solve  # noqa: E402
from atvsteer.ocp.transcription import TERMS, MultipleShooting  # noqa: E402


def rockit_lane_change(pr, model, T, w_guess, scales, expand):
    """Build and solve the lane change with rockit; return (build s, solve s, stats, f)."""
    from rockit import DirectCollocation, Ocp

    t0 = time.perf_counter()
    lay, N = T.layout, T.N
    names = T.states
    p = model.p_value(pr.vehicle)
    ufix = model.default_inputs(pr.speed, pr.vehicle)
    path = pr.path
    ocp = Ocp(t0=0, T=path.length)
    st = {n: ocp.state(scale=lay.scale[n]) for n in names}
    nz, nw = model.nz, len(model.w_names)
    alg = ocp.algebraic(nz + nw, scale=ca.DM(np.concatenate([T.z_scale, T.w_scale])))
    u = ocp.control(scale=lay.scale["steer_rate"])
    z, w = alg[:nz], alg[nz:]
    kap_fn = ca.interpolant("kappa", "linear", [path.s], path.kappa)
    kap = kap_fn(ocp.t)
    xm = ca.vertcat(*[st.get(n, 0) for n in model.state_names])
    u_full = ca.vertcat(*lay.model_inputs(model, list(ufix), st.__getitem__,
                                          {"steer_rate": u}.__getitem__))
    res, alg_eq, xdot, y, loads = model.implicit(xm, z, w, u_full, p)
    e_y, e_psi, vx, vy, r = (st[n] for n in ("e_y", "e_psi", "vx", "vy", "r"))
    sdot = (vx * ca.cos(e_psi) - vy * ca.sin(e_psi)) / (1 - kap * e_y)
    rate = {"e_y": vx * ca.sin(e_psi) + vy * ca.cos(e_psi), "e_psi": r - kap * sdot, "t": 1}
    for n in lay.model_states:
        rate[n] = xdot[model.state_names.index(n)]
    for n in names:
        ocp.set_der(st[n], rate[n] / sdot)
    ocp.add_alg(res)
    ocp.add_alg(alg_eq)
    # end wheels of each track, over the mean wheel load
    lo, start = [], 0
    for unit in model.vehicle.units:
        n = model.vehicle.unit(unit).road_wheels
        G = pr.vehicle.unit(unit).mass * pr.vehicle.terrain.gravity
        for j in range(2):
            for i in (0, n - 1):
                lo.append(loads[start + j * n + i] / (G / (2 * n)))
        start += 2 * n
    for expr in ([-pr.tolerance <= e_y, e_y <= pr.tolerance, vx >= 0.2 * pr.speed,
                  -pr.zeta_max <= st["zeta"], st["zeta"] <= pr.zeta_max]
                 + [q >= 0 for q in lo]):
        ocp.subject_to(expr, grid="integrator_roots")
    ocp.subject_to(-pr.rate_max <= u)
    ocp.subject_to(u <= pr.rate_max)
    x0 = T.x0_value()
    ocp.subject_to(ocp.at_t0(ca.vertcat(*[st[n] for n in names])) == x0)
    slip = y[model.index("slip_power")] / sdot
    ocp.add_objective(ocp.integral(slip) / scales[TERMS.index("slip")])
    ocp.method(DirectCollocation(N=N, M=1, degree=3, scheme="radau"))
    ocp.solver("ipopt", {"expand": expand, "print_time": False, "record_time": True,
                         "ipopt.print_level": 0,
                         "ipopt.sb": "yes", "ipopt.tol": 1e-8, "ipopt.max_iter": 500})
    aug = ocp._transcribed  # transcribe now, to write the guess into its variables
    meth, opti = aug._method, aug._method.opti
    X, U, V = T.unpack(w_guess)
    for k in range(N + 1):
        opti.set_initial(meth.X[k], X[k])
    for k in range(N):
        opti.set_initial(meth.U[k], U[k])
        pts = V[k]  # (3, states | z | w) at the Radau points
        opti.set_initial(meth.Xc_pure[k], pts[:, :len(names)].T)
        opti.set_initial(meth.Zc[k][0], pts[:, len(names):].T)
    opti.set_initial(meth.Zc_vars_base[:, N], V[N - 1][-1, len(names):])
    t_build = time.perf_counter() - t0
    t0 = time.perf_counter()
    try:
        sol = ocp.solve()
        stats = sol.stats
        f = float(sol.value(opti.f))
    except RuntimeError:
        stats = opti.stats()
        f = float("nan")
    return t_build, time.perf_counter() - t0, stats, f


def main(N: int) -> None:
    pr = Problem(vehicle_from_preset("full_size", "articulated"), lane_change(3.5, 30.0), 2.0,
                 regularization=0.0)
    model = build_model(pr.vehicle)
    base = run_baseline(pr, model)
    rows = {}
    for name, comp in (("ours, uncompiled", False), ("ours, compiled (cache filled)", True)):
        if comp:  # fill the cache first: a second run of the structure
            solve(pr, MultipleShooting(N), model=model, baseline=base, resimulate=False)
        t0 = time.perf_counter()
        T = MultipleShooting(N).build(pr, model)
        r = solve(pr, transcribed=T, model=model, baseline=base, resimulate=False,
                  homotopy=False, compile=comp)
        sm = r.summary
        total = time.perf_counter() - t0
        rows[name] = (total - sm["solve_wall_time_s"], sm["solve_wall_time_s"],
                      sm["iterations"], sm["objective"]["value_nlp"], sm["solver_status"],
                      sm["solve_wall_time_s"])
    T = MultipleShooting(N).build(pr, model)
    w_guess = guess_from_simulation(T, base)
    scales = np.maximum(np.abs(T.terms(w_guess, np.ones(len(TERMS)))), 1e-9)
    try:
        for expand in (False, True):
            b, s_, st, f = rockit_lane_change(pr, model, T, w_guess, scales, expand)
            # solve = the whole ocp.solve() call (rockit builds its nlpsol, and expands
            # it, there); IPOPT's own time is kept for the time per iteration
            rows[f"rockit, expand={expand}"] = (b, s_, st.get("iter_count", -1), f,
                                                st.get("return_status", "?"),
                                                st.get("t_wall_total", s_))
    except ImportError:
        print("rockit is not installed: pip install -e '.[bench]'")
    print(f"lane change, N = {N}, IPOPT, one core, the same NLP (no regularisation)")
    print(f"{'':32s} {'build s':>8s} {'solve s':>8s} {'total s':>8s} {'iter':>5s} "
          f"{'s/iter':>7s} {'objective':>12s}  status   (s/iter: IPOPT's own time)")
    for name, (b, s_, it, f, status, t_ip) in rows.items():
        print(f"{name:32s} {b:8.2f} {s_:8.2f} {b + s_:8.2f} {it:5d} {t_ip / max(it, 1):7.4f} "
              f"{f:12.9f}  {status}")
    ours = rows["ours, compiled (cache filled)"]
    peers = [v for k, v in rows.items() if k.startswith("rockit")]
    if peers:
        best = min(peers, key=lambda v: v[0] + v[1])
        fastest_iter = min(v[5] / max(v[2], 1) for v in peers)
        r_total = (best[0] + best[1]) / (ours[0] + ours[1])
        r_iter = (ours[5] / max(ours[2], 1)) / fastest_iter
        print(f"best rockit build + solve over ours (compiled): {r_total:.1f}x (goal >= 10x: "
              f"{'met' if r_total >= 10 else 'MISSED'}); our time per iteration over rockit's "
              f"fastest: {r_iter:.2f} (goal <= 1: {'met' if r_iter <= 1 else 'MISSED'})")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 100)
