"""Optimal steering: solve time and iterations against N, IPOPT against FATROP, cold
against warm start, on the full-size lane change (3.5 m over 30 m at 2 m/s, objective
slip, corridor 0.1 m, one Radau IIA step per interval).

Run: ``python benchmarks/bench_ocp.py [N ...]`` (default 50 100 200 400). Times are
wall seconds on one core, measured in this run: ``build`` is the transcription plus
the ``nlpsol`` that ``solve()`` builds (timed by it: one solver, its options);
``cold`` starts from the baseline controller's run;
``warm`` re-solves from the cold solution with its multipliers. Goal: N = 100 under
5 s cold and under 1 s warm.
"""

import os
import sys
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

from atvsteer.dynamics import build_model, vehicle_from_preset  # noqa: E402
from atvsteer.ocp.baseline import run_baseline  # noqa: E402
from atvsteer.ocp.path import lane_change  # noqa: E402
from atvsteer.ocp.problem import Problem  # noqa: E402
from atvsteer.ocp.solver import SolveOptions, solve  # noqa: E402
from atvsteer.ocp.transcription import MultipleShooting  # noqa: E402


def main(Ns):
    pr = Problem(vehicle_from_preset("full_size", "articulated"), lane_change(3.5, 30.0), 2.0)
    model = build_model(pr.vehicle)
    t0 = time.perf_counter()
    base = run_baseline(pr, model)
    print(f"baseline controller run: {time.perf_counter() - t0:.2f} s")
    print(f"{'solver':7s} {'N':>4s} {'vars':>6s} {'build s':>8s} {'cold s':>7s} {'iter':>5s} "
          f"{'warm s':>7s} {'iter':>5s} {'objective':>10s}  status")
    results = {}
    for solver in ("ipopt", "fatrop"):
        for N in Ns:
            if solver == "fatrop" and N > 100:
                continue
            t0 = time.perf_counter()
            T = MultipleShooting(N).build(pr, model)
            t_tr = time.perf_counter() - t0
            # the one nlpsol that solve() builds (with its options) is timed by solve()
            cold = solve(pr, transcribed=T, baseline=base,
                         options=SolveOptions(solver=solver, resimulate=False, homotopy=False))
            cs = cold.summary
            build = t_tr + cs["build_wall_time_s"]
            warm = solve(pr, transcribed=T, baseline=base, warm_from=cold,
                         options=SolveOptions(solver=solver, resimulate=False))
            ws = warm.summary
            results[(solver, N)] = cs
            print(f"{solver:7s} {N:4d} {T.size['variables']:6d} {build:8.2f} "
                  f"{cs['solve_wall_time_s']:7.2f} {cs['iterations']:5d} "
                  f"{ws['solve_wall_time_s']:7.2f} {ws['iterations']:5d} "
                  f"{cs['objective']['value_nlp']:10.6f}  {cs['solver_status']} / "
                  f"{ws['solver_status']}", flush=True)
            if solver == "ipopt" and N == 100:
                goal_c, goal_w = cs["solve_wall_time_s"] < 5, ws["solve_wall_time_s"] < 1
                print(f"        goal N = 100: cold < 5 s {'met' if goal_c else 'MISSED'}, "
                      f"warm < 1 s {'met' if goal_w else 'MISSED'}", flush=True)
    for N in Ns:
        if ("fatrop", N) in results:
            i, f = results[("ipopt", N)], results[("fatrop", N)]
            print(f"N = {N}: FATROP / IPOPT cold time ratio "
                  f"{f['solve_wall_time_s'] / i['solve_wall_time_s']:.2f}, objective "
                  "difference "
                  f"{abs(f['objective']['value_nlp'] - i['objective']['value_nlp']):.1e}")


if __name__ == "__main__":
    main([int(a) for a in sys.argv[1:]] or [50, 100, 200, 400])
