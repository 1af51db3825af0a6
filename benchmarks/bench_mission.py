"""Mission design: what one design for four tasks costs, against one task and a study.

The mission is ``scenarios/cases/mission_duty.toml`` (four tasks of the full-size
articulated vehicle: the lane change and the 90-degree turn on hard ground and on snow)
at N intervals per task (default 60), with four design variables: the joint's position
on both units, the front differential's bias and the steering actuator's torque rating.
Printed, all measured in this run:

1. the joint NLP of the four tasks against ``optimize`` of one task (the lane change,
   the same N; build and solve): the ratio of wall times (goal: below 25);
2. the joint NLP's iterations with one task and with four, the same design variables
   (goal: at most 1.5 times);
3. the decomposition (outer SLSQP over the design, each task's optimum inside, on
   ``--workers`` processes) beside the joint NLP: wall times, objectives, designs;
4. a Latin-hypercube study over the same variables (``--samples`` points, default 500,
   each point every task's optimal steering with the design held, on ``--workers``
   processes): its best point against the design found, the optimum of a quadratic fit
   of the study against the design found (each variable as a share of its range), and
   the ratio of the design's wall time to the study's (goal: below 1/20).

Run: ``python benchmarks/bench_mission.py [--intervals 60] [--samples 500] [--workers 2]
[--skip-decomposition] [--skip-study]``.
"""

import argparse
import dataclasses
import time

import numpy as np

from atvsteer.ocp.mission import DesignVariable, Mission, objective_at, prepare, solve_mission
from atvsteer.ocp.solver import SolveOptions, solve
from atvsteer.ocp.transcription import MultipleShooting
from atvsteer.scenarios.mission_run import load_mission
from atvsteer.scenarios.paper import CASES
from atvsteer.studies.design import Design
from atvsteer.studies.mission import solve_decomposed
from atvsteer.studies.runner import pool_map

_BUILT: dict = {}


def mission_of(intervals: int) -> Mission:
    """The duty mission at ``intervals`` per task, with the four design variables."""
    m = load_mission(CASES / "mission_duty.toml").mission
    tasks = tuple(dataclasses.replace(t, transcription=MultipleShooting(intervals))
                  for t in m.tasks)
    v = tasks[0].problem.vehicle
    design = (DesignVariable("joint.front_to_joint", 2.5, 3.7, v.joint.front_to_joint),
              DesignVariable("joint.joint_to_rear", 2.5, 3.7, v.joint.joint_to_rear),
              DesignVariable("front.bias", -0.05, 0.05, v.front.bias),
              DesignVariable("steering.torque_max", 2000.0, 40000.0, 40000.0))
    return Mission(tasks, design)


def _point(item):
    """One study point: the mission's objective with the design held (a worker's NLP)."""
    intervals, point = item
    if intervals not in _BUILT:
        _BUILT[intervals] = prepare(mission_of(intervals))
    return objective_at(_BUILT[intervals], point)


def _quadratic_optimum(points: np.ndarray, values: np.ndarray, lo, hi) -> np.ndarray:
    """The minimiser within the bounds of a least-squares quadratic fit (unit cube)."""
    from scipy.optimize import minimize

    z = (points - lo) / (hi - lo)
    n = z.shape[1]
    pairs = [(i, j) for i in range(n) for j in range(i, n)]

    def feats(z):
        z = np.atleast_2d(z)
        return np.column_stack([np.ones(len(z)), z, *[z[:, i] * z[:, j] for i, j in pairs]])

    coef, *_ = np.linalg.lstsq(feats(z), values, rcond=None)
    best = z[np.argmin(values)]
    res = minimize(lambda x: float((feats(x) @ coef)[0]), best, bounds=[(0, 1)] * n)
    return res.x


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--intervals", type=int, default=60)
    ap.add_argument("--samples", type=int, default=500)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--skip-study", action="store_true")
    ap.add_argument("--skip-decomposition", action="store_true")
    args = ap.parse_args()
    m = mission_of(args.intervals)

    lane = m.tasks[0]
    t0 = time.perf_counter()
    one = solve(lane.problem, lane.transcription, options=SolveOptions(resimulate=False))
    t_one = time.perf_counter() - t0
    print(f"one task (optimize {lane.name}, N = {args.intervals}): {t_one:.1f} s "
          f"({one.summary['iterations']} iterations, {one.summary['status']})")

    t0 = time.perf_counter()
    joint = solve_mission(m, resimulate=False)
    t_joint = time.perf_counter() - t0
    print(f"joint NLP, {len(m.tasks)} tasks and {len(m.design)} design variables: "
          f"{t_joint:.1f} s (build {joint.solver['build_wall_s']:.1f} s, solve "
          f"{joint.solver['solve_wall_s']:.1f} s, {joint.solver['iterations']} iterations, "
          f"{joint.status}); ratio to one task {t_joint / t_one:.1f} (goal < 25)")
    print("  design: " + ", ".join(f"{k} = {v:.5g}" for k, v in joint.design.items())
          + f"; objective {joint.objective:.8g}")

    single = solve_mission(dataclasses.replace(m, tasks=(lane,)), resimulate=False)
    print(f"iterations: one task {single.solver['iterations']}, {len(m.tasks)} tasks "
          f"{joint.solver['iterations']}: ratio "
          f"{joint.solver['iterations'] / single.solver['iterations']:.2f} (goal <= 1.5)")

    if not args.skip_decomposition:
        t0 = time.perf_counter()
        dec = solve_decomposed(m, workers=args.workers)
        t_dec = time.perf_counter() - t0
        print(f"decomposition on {args.workers} workers: {t_dec:.1f} s ({dec.solver['iterations']} "
              f"outer iterations, {dec.solver['inner_iterations']} inner, {dec.status}); "
              f"objective {dec.objective:.8g} (joint {joint.objective:.8g}, relative difference "
              f"{abs(dec.objective / joint.objective - 1):.1e}); joint / decomposition wall "
              f"{t_joint / t_dec:.2f}")

    if args.skip_study:
        return
    lo = np.array([dv.lower for dv in m.design])
    hi = np.array([dv.upper for dv in m.design])
    d = Design("lhs", {dv.key: [dv.lower, dv.upper] for dv in m.design}, args.samples, 0)
    points = d.points()
    t0 = time.perf_counter()
    values = np.array([v for _, v in sorted(pool_map(
        _point, [(args.intervals, p) for p in points], args.workers))])
    t_study = time.perf_counter() - t0
    ok = np.isfinite(values)
    P = np.array([[p[dv.key] for dv in m.design] for p in points])
    k = int(np.nanargmin(values))
    print(f"study: {args.samples} points on {args.workers} workers, {t_study:.0f} s "
          f"({int((~ok).sum())} points with a task not done); best {values[k]:.8g} at "
          + ", ".join(f"{dv.key} = {P[k, i]:.5g}" for i, dv in enumerate(m.design)))
    print(f"  the design found {joint.objective:.8g} is "
          + ("at least as good" if joint.objective <= values[k] * (1 + 1e-9) else "WORSE")
          + f" ({(1 - joint.objective / values[k]):+.3%} below the best point)")
    fit = _quadratic_optimum(P[ok], values[ok], lo, hi)
    found = (np.array([joint.design[dv.key] for dv in m.design]) - lo) / (hi - lo)
    print("  quadratic fit's optimum (share of each range) "
          + ", ".join(f"{dv.key} {f:.3f}" for dv, f in zip(m.design, fit, strict=True))
          + "; the design found " + ", ".join(f"{f:.3f}" for f in found)
          + f"; largest difference {np.max(np.abs(fit - found)):.3f} of a range")
    print(f"  wall time: design (joint) / study = {t_joint / t_study:.3f} (goal < 0.05)")


if __name__ == "__main__":
    main()
