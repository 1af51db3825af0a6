"""Slopes: the success suite on random height maps, and the cost of a slope.

Run: ``python benchmarks/bench_slopes.py [count] [N] [seed]`` (default 30 100 0).

1. **Success on height maps.** The success suite's random paths
   (``bench_success.py``: a lead-in, then clothoids, arcs and straights within the
   layout's reach; layouts, presets and objectives in turn), each on its own random
   height map: a plane of random direction and a Gaussian hummock or ditch on the path,
   their steepest slopes together at most 20 degrees (sin 20 deg), drawn from the seed.
   Each case is solved on the map and, for the time ratio, on level ground; it prints
   the share converged (goal: at least 99 %), every failure with its reason, and the
   median ratio of the solver's wall time on the map to level ground's (goal: at most
   1.3), both solved on their optimised stage code (the build policy ``now``). A map is
   part of the model's structure, so each case compiles its own stage code: the build is
   timed apart and not in the ratio.
2. **Simulation on a height map.** The Fig. 6 articulated case (full size, 4 deg/s,
   10 s, samples every 0.05 s, IDAS) on level ground, on a plane of 10 degrees, on a map
   of analytic features (a plane, a hummock, a ditch) and on the gridded example map
   ``examples/data/rolling_field.csv``, on the compiled model code (built first; the
   grounds run in turn, 15 rounds, the best of each): the ratio of each run's wall time
   to level ground's (goal: at most 1.3), IDAS's internal steps (which the ground
   changes: the motion is another, and IDAS resolves it) and the integrator's time per
   step against level ground's (the cost of evaluating the model on the ground).

The ratios are measured in one run on one machine; the machines are shared, so the
absolute times vary.
"""

import dataclasses
import math
import os
import statistics
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from atvsteer.dynamics import build_model, vehicle_from_preset  # noqa: E402
from atvsteer.dynamics.ground import Feature, GroundParams, read_height_grid  # noqa: E402
from atvsteer.dynamics.programs import ramp_hold  # noqa: E402
from atvsteer.dynamics.simulate import simulate  # noqa: E402
from atvsteer.ocp.compare import steady_reach  # noqa: E402
from atvsteer.ocp.path import from_segments, random_path  # noqa: E402
from atvsteer.ocp.problem import PathReachError, Problem, check_reach, min_turn_radius  # noqa: E402
from atvsteer.ocp.solver import SolveOptions, solve  # noqa: E402
from atvsteer.ocp.transcription import MultipleShooting  # noqa: E402

LAYOUTS = ("articulated", "single", "coupled")
PRESETS = {"full_size": (2.0, 0.1), "scale_model": (0.2, 0.02)}
OBJECTIVES = ("slip", "torque")
MAX_SLOPE = math.sin(math.radians(20.0))
GOAL_SUCCESS, GOAL_RATIO = 0.99, 1.3
MAP = Path(__file__).resolve().parents[1] / "examples" / "data" / "rolling_field.csv"


def random_ground(rng, path, scale: float) -> GroundParams:
    """A plane of random direction and a hummock or a ditch on the path, <= 20 deg."""
    total = float(rng.uniform(0.0, MAX_SLOPE))
    share = float(rng.uniform(0.3, 0.9))
    plane = Feature(kind="plane", angle=math.degrees(math.asin(total * share)),
                    direction=float(rng.uniform(-180, 180)))
    width = float(rng.uniform(2.0, 6.0)) * scale
    bump = total * (1 - share) * width / (math.sqrt(2) * math.exp(-0.5)) * 0.999
    s0 = float(rng.uniform(0.2, 0.8)) * path.length
    x, y, heading = (float(a) for a in path.pose(s0))
    if rng.random() < 0.5:
        feat = Feature(kind="hummock", height=bump, radius=width, x=x, y=y)
    else:
        d = float(rng.uniform(-60, 60)) + math.degrees(heading)
        pos = x * math.cos(math.radians(d)) + y * math.sin(math.radians(d))
        feat = Feature(kind="ditch", depth=bump, width=width, position=pos, direction=d)
    return GroundParams(features=(plane, feat))


_REACH: dict = {}


def reach(problem) -> float:
    key = (problem.vehicle.layout, problem.speed)
    if key not in _REACH:
        _REACH[key] = steady_reach(problem, build_model(problem.vehicle)).radius
    return _REACH[key]


def draw_cases(count: int, seed: int):
    """(number, label, problem on the map, the same on level ground)."""
    rng = np.random.default_rng(seed)
    for i in range(count):
        layout = LAYOUTS[i % 3]
        preset = list(PRESETS)[(i // 3) % 2]
        objective = OBJECTIVES[(i // 6) % 2]
        speed, tol = PRESETS[preset]
        v = vehicle_from_preset(preset, layout)
        scale = 1.0 if preset == "full_size" else 0.1
        probe = Problem(v, from_segments([{"kind": "straight", "length": 10 * scale}]), speed,
                        {objective: 1.0}, tolerance=tol)
        k_max = 0.6 / max(min_turn_radius(probe), reach(probe))
        for _ in range(20):
            level = Problem(v, random_path(rng, k_max, scale), speed, {objective: 1.0},
                            tolerance=tol)
            try:
                check_reach(level)
                break
            except PathReachError:
                continue
        ground = random_ground(rng, level.path, scale)
        mapped = dataclasses.replace(level, vehicle=dataclasses.replace(v, ground=ground))
        steep = math.degrees(math.asin(min(1.0, sum(f.max_slope for f in ground.features))))
        label = (f"{i:3d} {layout:11s} {preset:11s} {objective:6s} L = "
                 f"{level.path.length:5.1f} m, slopes <= {steep:4.1f} deg")
        yield i, label, mapped, level


def success(count: int, N: int, seed: int) -> None:
    from atvsteer.dynamics.codegen import policy_set

    with policy_set("now"):  # both on their optimised stage code, built before the solve
        _success(count, N, seed)


def _success(count: int, N: int, seed: int) -> None:
    ok, ratios, per_it, builds, failures = 0, [], [], [], []
    t_all = time.perf_counter()
    for _, label, mapped, level in draw_cases(count, seed):
        tr = MultipleShooting(N)
        opts = SolveOptions(max_wall_time=300)
        t0 = time.perf_counter()
        r = solve(mapped, tr, options=opts)
        sm = r.summary
        builds.append(sm["build_wall_time_s"])
        r0 = solve(level, tr, options=opts)
        if r.success:
            ok += 1
            if r0.success:
                s0 = r0.summary
                ratios.append(sm["solve_wall_time_s"] / s0["solve_wall_time_s"])
                per_it.append((sm["solve_wall_time_s"] / max(sm["iterations"], 1))
                              / (s0["solve_wall_time_s"] / max(s0["iterations"], 1)))
        else:
            failures.append(f"{label}: {sm['status']} (attempts: " + ", ".join(
                f"{a['start']}: {a['status']} after {a['iterations']}"
                for a in sm["attempts"]) + ")")
        print(f"{label}: {'ok' if r.success else 'FAILED':6s} {sm['iterations']:3d} "
              f"iterations, {sm['solve_wall_time_s']:6.2f} s solve (level "
              f"{r0.summary['solve_wall_time_s']:5.2f} s), {time.perf_counter() - t0:5.1f} s "
              "in all", flush=True)
    n = count
    med = statistics.median(ratios) if ratios else math.nan
    print(f"\n{n} cases on random height maps at N = {N} (seed {seed}), "
          f"{time.perf_counter() - t_all:.0f} s: converged {ok} ({ok / n:.1%}); goal "
          f"{GOAL_SUCCESS:.0%}: {'met' if ok >= GOAL_SUCCESS * n else 'MISSED'}")
    print(f"solver wall time on the map / on level ground: median {med:.3f}, "
          f"p90 {np.percentile(ratios, 90) if ratios else math.nan:.3f} over {len(ratios)} "
          f"pairs; goal <= {GOAL_RATIO}: {'met' if med <= GOAL_RATIO else 'MISSED'}; per "
          f"iteration: median {statistics.median(per_it) if per_it else math.nan:.3f}")
    print(f"NLP build (a new map each case: its stage code compiled): median "
          f"{statistics.median(builds):.2f} s")
    for f in failures:
        print("  failure:", f)


def _steps(model) -> int | None:
    """IDAS's internal steps in the model's last run (None if CasADi does not say).

    Read from the statistics of the compiled-code integrators cached on the model, one
    per segment of the run; memory 1 is the one ``simulate`` evaluates through its buffer.
    """
    total = 0
    for key, value in model.cache.items():
        if isinstance(key, tuple) and key[0] == "integrator" and key[-1]:
            try:
                total += int(value[0].stats(1)["nsteps"])
            except (RuntimeError, KeyError):
                return None
    return total or None


def simulation(rounds: int = 15) -> None:
    base = vehicle_from_preset("full_size", "articulated")
    grounds = {
        "level": GroundParams(),
        "plane 10 deg": GroundParams(grade=3.0, cross_slope=9.5),
        "map of features": GroundParams(features=(
            Feature(kind="plane", angle=6.0, direction=60.0),
            Feature(kind="hummock", height=0.3, radius=4.0, x=12.0, y=2.0),
            Feature(kind="ditch", depth=0.2, width=2.0, position=8.0, direction=20.0))),
        "gridded map": GroundParams(grid=read_height_grid(MAP)),
    }
    runs = {}
    for name, ground in grounds.items():
        m = build_model(dataclasses.replace(base, ground=ground))
        prog = ramp_hold(m, 2.0, math.radians(4.0))
        r = simulate(m, prog, 10.0, 0.05)  # builds the compiled code (in the background)
        for _ in range(600):  # wait for the library, at most 60 s
            if r.stats["model_code"] == "compiled":
                break
            time.sleep(0.1)
            r = simulate(m, prog, 10.0, 0.05)
        runs[name] = (m, prog)
    best = {name: (math.inf, math.inf) for name in runs}
    steps, okay = {}, {}
    for _ in range(rounds):  # the grounds in turn, so that a busy spell hits them all
        for name, (m, prog) in runs.items():
            t0 = time.perf_counter()
            r = simulate(m, prog, 10.0, 0.05)
            wall = time.perf_counter() - t0
            best[name] = (min(best[name][0], wall),
                          min(best[name][1], r.stats["integrate_s"]))
            steps[name], okay[name] = _steps(m), r.success and r.stats["model_code"] == \
                "compiled"
    lv_wall, lv_int = best["level"]
    print(f"Simulation of Fig. 6 (full size, 4 deg/s, 10 s, samples every 0.05 s, IDAS, "
          f"compiled model code; best of {rounds}, the grounds in turn):")
    for name, (wall, integ) in best.items():
        n = steps[name]
        per = f"{integ / n * 1e6:5.1f} us per step, {integ / n / (lv_int / steps['level']):.3f}" \
            if n and steps["level"] else "steps n/a"
        print(f"  {name:16s}: {wall * 1e3:6.2f} ms ({'ok' if okay[name] else 'FAILED'}), "
              f"{wall / lv_wall:.3f} x level; IDAS {n} steps, {per} x level's per step")
    for name in ("map of features", "gridded map"):
        ratio = best[name][0] / lv_wall
        print(f"  simulation on the {name} / level: {ratio:.3f}; goal <= {GOAL_RATIO}: "
              f"{'met' if ratio <= GOAL_RATIO else 'MISSED'}")


if __name__ == "__main__":
    args = [int(a) for a in sys.argv[1:4]]
    count, N, seed = args + [30, 100, 0][len(args):]
    simulation()
    success(count, N, seed)
