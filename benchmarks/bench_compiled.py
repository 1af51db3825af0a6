"""Compiled stage derivatives against the uncompiled NLP, one process, one core.

The full-size lane change (3.5 m over 30 m at 2 m/s, minimal slip, N intervals):
build (transcription, stage code, ``nlpsol``) plus cold solve from the baseline run,
for the uncompiled NLP, for the compiled one with an empty cache (it compiles the quick
library, -O0, and starts the optimised one in the background), with the cache filled
(a later run, once the optimised library is there), and a warm re-solve (primal and
dual start). Prints the ratios measured in this run. Goals (issue 11): warm cache under 1 s,
empty cache under the uncompiled build plus solve, warm re-solve under 0.1 s.

Run: ``python benchmarks/bench_compiled.py [N]`` (default 100).
"""

import os
import sys
import tempfile
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

from atvsteer.dynamics import build_model, vehicle_from_preset  # noqa: E402
from atvsteer.ocp import compiled  # noqa: E402
from atvsteer.ocp.baseline import run_baseline  # noqa: E402
from atvsteer.ocp.path import lane_change  # noqa: E402
from atvsteer.ocp.problem import Problem  # noqa: E402
from atvsteer.ocp.solver import SolveOptions, make_solver, solve, stage_code  # noqa: E402
from atvsteer.ocp.transcription import MultipleShooting  # noqa: E402


def _run(pr, model, base, N, compile_, warm_from=None):
    t0 = time.perf_counter()
    T = MultipleShooting(N).build(pr, model)
    cs, info = stage_code(T, "ipopt", compile_)
    make_solver(T, "ipopt", compiled=cs)
    build = time.perf_counter() - t0
    res = solve(pr, transcribed=T, baseline=base,
                options=SolveOptions(resimulate=False, homotopy=False, compile=compile_))
    sm = res.summary
    warm = None
    if warm_from:
        make_solver(T, "ipopt", warm=True, compiled=cs)
        warm = solve(pr, transcribed=T, baseline=base, warm_from=res,
                     options=SolveOptions(resimulate=False, compile=compile_)).summary
    return build, sm, info, warm


def main(N: int) -> None:
    pr = Problem(vehicle_from_preset("full_size", "articulated"), lane_change(3.5, 30.0), 2.0)
    model = build_model(pr.vehicle)
    base = run_baseline(pr, model)
    with tempfile.TemporaryDirectory() as tmp:
        os.environ[compiled.CACHE_ENV] = tmp
        rows = {}
        rows["uncompiled"] = _run(pr, model, base, N, False, warm_from=True)
        rows["compiled, empty cache"] = _run(pr, model, base, N, True)
        key = rows["compiled, empty cache"][2]["key"]
        best = os.path.join(tmp, f"stage_{key}{compiled.OPT_LEVEL}.so")
        t0 = time.perf_counter()
        while not os.path.exists(best) and time.perf_counter() - t0 < 300:
            time.sleep(0.2)  # the optimised build, in the background
        print(f"the background {compiled.OPT_LEVEL} build was ready "
              f"{time.perf_counter() - t0:.1f} s after the first run ended")
        rows["compiled, cache filled"] = _run(pr, model, base, N, True, warm_from=True)
    print(f"lane change, N = {N}, IPOPT, one core")
    print(f"{'':24s} {'build s':>8s} {'solve s':>8s} {'total s':>8s} {'iter':>5s} "
          f"{'s/iter':>7s} {'objective':>12s}  stage code")
    tot = {}
    for name, (build, sm, info, _) in rows.items():
        tot[name] = build + sm["solve_wall_time_s"]
        it = max(sm["iterations"], 1)
        print(f"{name:24s} {build:8.3f} {sm['solve_wall_time_s']:8.3f} {tot[name]:8.3f} "
              f"{sm['iterations']:5d} {sm['solve_wall_time_s'] / it:7.4f} "
              f"{sm['objective']['value_nlp']:12.9f}  {info['status']}")
    wu = rows["uncompiled"][3]
    wc = rows["compiled, cache filled"][3]
    print(f"warm re-solve: uncompiled {wu['solve_wall_time_s']:.3f} s ({wu['iterations']} "
          f"iterations), compiled {wc['solve_wall_time_s']:.3f} s ({wc['iterations']})")
    u, e, f = (tot[k] for k in ("uncompiled", "compiled, empty cache",
                                "compiled, cache filled"))
    solve_ratio = (rows["compiled, cache filled"][1]["solve_wall_time_s"]
                   / rows["uncompiled"][1]["solve_wall_time_s"])
    print(f"ratios to the uncompiled build + solve: empty cache {e / u:.2f}, cache filled "
          f"{f / u:.2f}; solve only {solve_ratio:.2f}")
    print(f"goals: cache filled < 1 s {'met' if f < 1 else 'MISSED'} ({f:.2f} s); empty "
          f"cache < uncompiled {'met' if e < u else 'MISSED'} ({e:.2f} s against {u:.2f} s); "
          f"warm re-solve < 0.1 s {'met' if wc['solve_wall_time_s'] < 0.1 else 'MISSED'}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 100)
