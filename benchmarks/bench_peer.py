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

The mission (``--mission``, issue 33): two lane changes of the same vehicle (3.5 m over
30 m at 2 m/s, weight 2; 2 m over 20 m at 1.5 m/s, weight 1) sharing one design
variable, the joint's position on the front unit, N = 40 each. In rockit: one parent
``Ocp`` with a stage per task (``ocp.stage``), each written as above; the design is a
static variable of each stage (``stage.variable()``, no grid; a parent's variable in a
stage's ODE is refused by rockit 0.6.7 as a free symbol), made one by an equality in
the parent, used by the stage's model in place of the vehicle's parameter, with our
bounds, start, scale and guess (each
task's pure-pursuit run at the starting design); the objective the weighted sum of the
stages' scaled objectives, as ours. Against ``ocp.mission.solve_mission`` (one NLP,
compiled stage code, a filled cache). Prints both, the ratio to a first solution
(build + solve) and whether the optimum is the same.

Run: ``python benchmarks/bench_peer.py [N]`` (default 100), ``python
benchmarks/bench_peer.py --mission [N]`` (default 40).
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
from atvsteer.ocp.solver import SolveOptions, guess_from_simulation, solve  # noqa: E402
from atvsteer.ocp.transcription import TERMS, MultipleShooting  # noqa: E402


def spatial_model(model, lay, pr, st, u, z, w, kap, p):
    """Our window's model in the arc length, in a peer's symbols.

    ``st``: the layout's states by name, ``u`` the articulation rate, ``z``, ``w`` the
    implicit form's unknowns (``Model.implicit``), ``kap`` the path's curvature, ``p``
    the parameter vector. Returns (residuals, algebraic equations, d/ds of each state
    by name, the model's outputs, the road-wheel loads, ds/dt).
    """
    ufix = model.default_inputs(pr.speed, pr.vehicle)
    xm = ca.vertcat(*[st.get(n, 0) for n in model.state_names])
    u_full = ca.vertcat(*lay.model_inputs(model, list(ufix), st.__getitem__,
                                          {"steer_rate": u}.__getitem__))
    res, alg_eq, xdot, y, loads = model.implicit(xm, z, w, u_full, p)
    e_y, e_psi, vx, vy, r = (st[n] for n in ("e_y", "e_psi", "vx", "vy", "r"))
    sdot = (vx * ca.cos(e_psi) - vy * ca.sin(e_psi)) / (1 - kap * e_y)
    rate = {"e_y": vx * ca.sin(e_psi) + vy * ca.cos(e_psi), "e_psi": r - kap * sdot, "t": 1}
    for n in lay.model_states:
        rate[n] = xdot[model.state_names.index(n)]
    return res, alg_eq, {n: rate[n] / sdot for n in st}, y, loads, sdot


def end_wheel_loads(model, pr, loads) -> list:
    """Each track's end wheels' loads over the mean wheel load (our NLP's load rows)."""
    lo, start = [], 0
    for unit in model.vehicle.units:
        n = model.vehicle.unit(unit).road_wheels
        G = pr.vehicle.unit(unit).mass * pr.vehicle.terrain.gravity
        for j in range(2):
            for i in (0, n - 1):
                lo.append(loads[start + j * n + i] / (G / (2 * n)))
        start += 2 * n
    return lo


def _rockit_task(stage, pr, model, T, scales, design=None):
    """Write one task into a rockit stage (its dynamics, constraints and objective).

    ``design``: (parameter name, rockit expression) put in the model's parameter vector
    in place of the vehicle's value. Returns the stage's scaled objective and a function
    that writes the guess ``w_guess`` into the transcribed stage (see the docstring).
    """
    from rockit import DirectCollocation

    lay, N = T.layout, T.N
    names = T.states
    p = ca.vertcat(*[float(v) for v in model.p_value(pr.vehicle)])
    if design is not None:
        name, d = design
        i = model.param_names.index(name)
        p = ca.vertcat(p[:i], d, p[i + 1:])
    path = pr.path
    st = {n: stage.state(scale=lay.scale[n]) for n in names}
    nz, nw = model.nz, len(model.w_names)
    alg = stage.algebraic(nz + nw, scale=ca.DM(np.concatenate([T.z_scale, T.w_scale])))
    u = stage.control(scale=lay.scale["steer_rate"])
    z, w = alg[:nz], alg[nz:]
    kap_fn = ca.interpolant("kappa", "linear", [path.s], path.kappa)
    kap = kap_fn(stage.t)
    res, alg_eq, rates, y, loads, sdot = spatial_model(model, lay, pr, st, u, z, w, kap, p)
    e_y, vx = st["e_y"], st["vx"]
    for n in names:
        stage.set_der(st[n], rates[n])
    stage.add_alg(res)
    stage.add_alg(alg_eq)
    lo = end_wheel_loads(model, pr, loads)
    for expr in ([-pr.tolerance <= e_y, e_y <= pr.tolerance, vx >= 0.2 * pr.speed,
                  -pr.options.zeta_max <= st["zeta"], st["zeta"] <= pr.options.zeta_max]
                 + [q >= 0 for q in lo]):
        stage.subject_to(expr, grid="integrator_roots")
    stage.subject_to(-pr.options.rate_max <= u)
    stage.subject_to(u <= pr.options.rate_max)
    x0 = T.x0_value()
    stage.subject_to(stage.at_t0(ca.vertcat(*[st[n] for n in names])) == x0)
    slip = y[model.index("slip_power")] / sdot
    stage.method(DirectCollocation(N=N, M=1, degree=3, scheme="radau"))

    def write_guess(meth, opti, w_guess):
        X, U, V = T.unpack(w_guess)
        for k in range(N + 1):
            opti.set_initial(meth.X[k], X[k])
        for k in range(N):
            opti.set_initial(meth.U[k], U[k])
            pts = V[k]  # (3, states | z | w) at the Radau points
            opti.set_initial(meth.Xc_pure[k], pts[:, :len(names)].T)
            opti.set_initial(meth.Zc[k][0], pts[:, len(names):].T)
        opti.set_initial(meth.Zc_vars_base[:, N], V[N - 1][-1, len(names):])

    return stage.integral(slip) / scales[TERMS.index("slip")], write_guess


def _rockit_solver(ocp, expand, tol):
    ocp.solver("ipopt", {"expand": expand, "print_time": False, "record_time": True,
                         "ipopt.print_level": 0,
                         "ipopt.sb": "yes", "ipopt.tol": tol, "ipopt.max_iter": 500})


def _rockit_solve(ocp, opti):
    """Solve; (solve s, stats, objective), the objective nan where IPOPT failed."""
    t0 = time.perf_counter()
    try:
        sol = ocp.solve()
        stats, f = sol.stats, float(sol.value(opti.f))
    except RuntimeError:
        sol, stats, f = None, opti.stats(), float("nan")
    return time.perf_counter() - t0, stats, f, sol


def rockit_lane_change(pr, model, T, w_guess, scales, expand):
    """Build and solve the lane change with rockit; return (build s, solve s, stats, f)."""
    from rockit import Ocp

    t0 = time.perf_counter()
    ocp = Ocp(t0=0, T=pr.path.length)
    obj, write_guess = _rockit_task(ocp, pr, model, T, scales)
    ocp.add_objective(obj)
    _rockit_solver(ocp, expand, 1e-8)
    aug = ocp._transcribed  # transcribe now, to write the guess into its variables
    meth, opti = aug._method, aug._method.opti
    write_guess(meth, opti, w_guess)
    t_build = time.perf_counter() - t0
    return (t_build, *_rockit_solve(ocp, opti)[:3])


def rockit_mission(tasks, model, key, bounds, start, expand, tol):
    """The two-task mission in rockit: a stage per task sharing one static variable.

    ``tasks``: (problem, weight, transcription, guess, scales) per task. The design
    variable is a static variable of each stage (``stage.variable()``, no grid: rockit
    0.6.7 refuses a parent's variable in a stage's ODE as a free symbol), used in its
    model (the parameter ``key``) and made one by equalities in the parent problem (on
    ``stage.at_t0(d)``); bounded and started as ours.
    Returns (build s, solve s, stats, objective, design value).
    """
    from rockit import Ocp

    t0 = time.perf_counter()
    ocp = Ocp()
    lo, hi = bounds
    writers, f, ds = [], 0, []
    for pr, weight, T, _, scales in tasks:
        stage = ocp.stage(t0=0, T=pr.path.length)
        d = stage.variable(scale=max(abs(lo), abs(hi)))
        stage.set_initial(d, start)
        obj, write_guess = _rockit_task(stage, pr, model, T, scales, (key, d))
        f = f + weight * obj
        writers.append(write_guess)
        ds.append(stage.at_t0(d))  # the stage's variable, as the parent sees it
    ocp.subject_to(lo <= ds[0])
    ocp.subject_to(ds[0] <= hi)
    for d in ds[1:]:  # one design: the stages' static variables equal
        ocp.subject_to(d == ds[0])
    ocp.add_objective(f)
    _rockit_solver(ocp, expand, tol)
    aug = ocp._transcribed
    opti = aug._method.opti
    for stage, write_guess, task in zip(aug._stages, writers, tasks, strict=True):
        write_guess(stage._method, opti, task[3])
    t_build = time.perf_counter() - t0
    t_solve, stats, fval, sol = _rockit_solve(ocp, opti)
    dval = float(sol.value(ds[0])) if sol is not None else float("nan")
    return t_build, t_solve, stats, fval, dval


def main(N: int) -> None:
    pr = Problem(vehicle_from_preset("full_size", "articulated"), lane_change(3.5, 30.0), 2.0,
                 regularization=0.0)
    model = build_model(pr.vehicle)
    base = run_baseline(pr, model)
    rows = {}
    for name, comp in (("ours, uncompiled", False), ("ours, compiled (cache filled)", True)):
        if comp:  # fill the cache first: a second run of the structure
            solve(pr, MultipleShooting(N), model=model, baseline=base,
                  options=SolveOptions(resimulate=False))
        t0 = time.perf_counter()
        T = MultipleShooting(N).build(pr, model)
        r = solve(pr, transcribed=T, model=model, baseline=base,
                  options=SolveOptions(resimulate=False, homotopy=False, compile=comp))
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


def main_mission(N: int) -> None:
    """Two tasks sharing the joint's position on the front unit: ours and rockit's."""
    from atvsteer.ocp.mission import DesignVariable, Mission, Task, solve_mission

    v = vehicle_from_preset("full_size", "articulated")
    tasks = (Task("lane_3.5m_2mps", Problem(v, lane_change(3.5, 30.0), 2.0,
                                            regularization=0.0), 2.0, MultipleShooting(N)),
             Task("lane_2m_1.5mps", Problem(v, lane_change(2.0, 20.0), 1.5,
                                            regularization=0.0), 1.0, MultipleShooting(N)))
    key, bounds = "joint.front_to_joint", (2.5, 3.7)
    start = v.joint.front_to_joint
    m = Mission(tasks, (DesignVariable(key, *bounds, start),))
    solve_mission(m, resimulate=False)  # fill the compile cache: a second run of it
    t0 = time.perf_counter()
    ours = solve_mission(m, resimulate=False)
    t_ours = time.perf_counter() - t0
    sv = ours.solver
    print(f"two-task mission (lane changes 3.5 m over 30 m at 2 m/s, weight 2; 2 m over 20 m "
          f"at 1.5 m/s, weight 1), N = {N} each, design {key} in {list(bounds)}, IPOPT tol "
          f"1e-10, no regularisation, one core")
    print(f"{'':30s} {'build s':>8s} {'solve s':>8s} {'total s':>8s} {'iter':>5s} "
          f"{'objective':>14s} {'design':>10s}  status")
    print(f"{'ours (joint NLP, compiled)':30s} {sv['build_wall_s']:8.2f} "
          f"{sv['solve_wall_s']:8.2f} {t_ours:8.2f} {sv['iterations']:5d} "
          f"{ours.objective:14.10f} {ours.design[key]:10.6f}  {sv['status']}")
    data = [(p.problem, p.task.weight, p.T, p.w0, p.scales) for p in ours.joint.parts]
    model = ours.joint.parts[0].model
    try:
        runs = [(e, rockit_mission(data, model, key, bounds, start, e, 1e-10))
                for e in (False, True)]
    except ImportError:
        print("rockit is not installed: pip install -e '.[bench]'")
        return
    for expand, (b, s_, st, f, dval) in runs:
        print(f"{f'rockit, expand={expand}':30s} {b:8.2f} {s_:8.2f} {b + s_:8.2f} "
              f"{st.get('iter_count', -1):5d} {f:14.10f} {dval:10.6f}  "
              f"{st.get('return_status', '?')}")
    best = min(b + s_ for _, (b, s_, *_rest) in runs)
    same = all(abs(f - ours.objective) <= 1e-6 * abs(ours.objective)
               and abs(dval - ours.design[key]) <= 1e-4 for _, (_, _, _, f, dval) in runs)
    print(f"fastest rockit to a first solution over ours: {best / t_ours:.1f}x (goal >= 10x: "
          f"{'met' if best / t_ours >= 10 else 'MISSED'}); the same optimum (objective to "
          f"1e-6, design to 1e-4 m): {'yes' if same else 'NO'}")


if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if a != "--mission"]
    if "--mission" in sys.argv:
        main_mission(int(args[0]) if args else 40)
    else:
        main(int(args[0]) if args else 100)
