"""Optimal steering of every layout: build, solve time and iterations at N = 100.

The full-size lane change (3.5 m over 30 m at 2 m/s, objective slip, corridor 0.1 m),
IPOPT from each layout's baseline controller, no re-simulation. Run:
``python benchmarks/bench_layouts.py [N]`` (default 100). Times are wall seconds on one
core, measured in this run; the ratio is each layout's cold solve time over the
articulated one's. Goal: every layout within 2x of the articulated time.
"""

import os
import sys
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

from atvsteer.dynamics import build_model, vehicle_from_preset  # noqa: E402
from atvsteer.ocp.compare import VARIANTS  # noqa: E402
from atvsteer.ocp.path import lane_change  # noqa: E402
from atvsteer.ocp.problem import Problem  # noqa: E402
from atvsteer.ocp.solver import SolveOptions, make_solver, solve  # noqa: E402
from atvsteer.ocp.transcription import MultipleShooting  # noqa: E402


def main(N):
    print(f"{'layout':22s} {'vars':>6s} {'build s':>8s} {'solve s':>8s} {'iter':>5s} "
          f"{'ratio':>6s}  status")
    ref = None
    for name, (layout, drive) in VARIANTS.items():
        kw = {"rear": {"drive": drive}} if drive else {}
        pr = Problem(vehicle_from_preset("full_size", layout, **kw), lane_change(3.5, 30.0),
                     2.0)
        model = build_model(pr.vehicle)
        t0 = time.perf_counter()
        T = MultipleShooting(N).build(pr, model)
        make_solver(T, "ipopt")
        build = time.perf_counter() - t0
        r = solve(pr, transcribed=T, options=SolveOptions(resimulate=False, homotopy=False))
        sm = r.summary
        t = sm["solve_wall_time_s"]
        ref = t if ref is None else ref
        print(f"{name:22s} {T.size['variables']:6d} {build:8.2f} {t:8.2f} "
              f"{sm['iterations']:5d} {t / ref:6.2f}  {sm['solver_status']}", flush=True)


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 100)
