"""Success suite: optimal steering on random paths, and why it fails where it fails.

Random paths from a seed: a straight lead-in, then 2 to 4 pieces of clothoids, arcs and
straights, with curvatures within the layout's reach (at most 0.6 of the largest
curvature of a steady turn within its steering bound, from the steady solver, and of
the no-slip one); a path the reach check refuses is drawn
again (counted, not a failure). Each path is solved for one layout (articulated,
single, coupled in turn), one preset (full size at 2 m/s, corridor 0.1 m; scale model
at 0.2 m/s, corridor 0.02 m) and one objective (slip, torque) in turn, with the
compiled stage derivatives. Each case is counted as converged cold (the first attempt
from the baseline), after the mesh continuation (the same problem on half the intervals
first), after the eps_v homotopy, or not at all, with the reason.

Run: ``python benchmarks/bench_success.py [count] [N] [seed] [only] [--terrain NAME]``
(default 200 100 0; ``only``, a comma-separated list of case numbers, solves those cases
alone, the paths drawn as in the whole suite; ``--terrain`` a soil preset such as
``snow`` or ``dry_sand`` runs the suite on that soil, docs/model.md section 3a).
Goal (issue 11; issue 20 on two soils): at least 99 % converged, every failure reported
with its reason.
"""

import collections
import os
import sys
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from atvsteer.dynamics import vehicle_from_preset  # noqa: E402
from atvsteer.dynamics.model import build_model  # noqa: E402
from atvsteer.ocp.compare import steady_reach  # noqa: E402
from atvsteer.ocp.path import from_segments, random_path  # noqa: E402
from atvsteer.ocp.problem import PathReachError, Problem, check_reach, min_turn_radius  # noqa: E402
from atvsteer.ocp.solver import SolveOptions, solve  # noqa: E402
from atvsteer.ocp.transcription import MultipleShooting  # noqa: E402

LAYOUTS = ("articulated", "single", "coupled")
PRESETS = {"full_size": (2.0, 0.1), "scale_model": (0.2, 0.02)}
OBJECTIVES = ("slip", "torque")


_REACH = {}


#: The soil preset of ``--terrain`` (None: the paper's hard ground).
TERRAIN: dict = {"preset": None}


def reach(problem) -> float:
    """Smallest steady turning radius of the layout and preset (steady solver), m."""
    key = (problem.vehicle.layout, problem.speed, TERRAIN["preset"])
    if key not in _REACH:
        _REACH[key] = steady_reach(problem, build_model(problem.vehicle)).radius
    return _REACH[key]


def draw_cases(count: int, seed: int):
    """The suite's cases in order: (number, label, problem, paths redrawn so far)."""
    rng = np.random.default_rng(seed)
    redrawn = 0
    for i in range(count):
        layout = LAYOUTS[i % 3]
        preset = list(PRESETS)[(i // 3) % 2]
        objective = OBJECTIVES[(i // 6) % 2]
        speed, tol = PRESETS[preset]
        soil = {"terrain": {"preset": TERRAIN["preset"]}} if TERRAIN["preset"] else {}
        v = vehicle_from_preset(preset, layout, **soil)
        scale = 1.0 if preset == "full_size" else 0.1
        probe = Problem(v, from_segments([{"kind": "straight", "length": 10 * scale}]), speed,
                        {objective: 1.0}, tolerance=tol)
        k_max = 0.6 / max(min_turn_radius(probe), reach(probe))
        for _ in range(20):
            pr = Problem(v, random_path(rng, k_max, scale), speed, {objective: 1.0},
                         tolerance=tol)
            try:
                check_reach(pr)
                break
            except PathReachError:
                redrawn += 1
        case = f"{i:3d} {layout:11s} {preset:11s} {objective:6s} L = {pr.path.length:5.1f} m"
        yield i, case, pr, redrawn


def main(count: int, N: int, seed: int, only: set[int] | None = None) -> None:
    tally = collections.Counter()
    failures, redrawn = [], 0
    t_all = time.perf_counter()
    for i, case, pr, redrawn in draw_cases(count, seed):
        if only is not None and i not in only:
            continue
        # a baseline that cannot drive the path no longer stops a solve: it starts from
        # the kinematic guess instead (summary "guess")
        r = solve(pr, MultipleShooting(N), options=SolveOptions(max_wall_time=300))
        sm = r.summary
        if r.success and len(sm["attempts"]) == 1:
            kind = "cold"
        elif r.success:  # the fallback whose attempt converged last
            kind = "mesh" if sm["attempts"][-1]["start"].startswith("mesh") else "homotopy"
        else:
            kind = "failed"
            failures.append(f"{case}: {sm['status']} (attempts: "
                            + ", ".join(f"{a['start']}: {a['status']} after {a['iterations']}"
                                        for a in sm["attempts"]) + ")")
        tally[kind] += 1
        print(f"{case}: {kind:8s} {sm['iterations']:3d} iterations, "
              f"{sm['solve_wall_time_s']:6.2f} s solve, from the {sm['guess']} guess",
              flush=True)
    n = sum(tally.values())
    ok = tally["cold"] + tally["mesh"] + tally["homotopy"]
    print(f"\n{n} cases at N = {N} (seed {seed}, terrain {TERRAIN['preset'] or 'friction'}, "
          f"{redrawn} paths redrawn by the reach check), "
          f"{time.perf_counter() - t_all:.0f} s: converged cold {tally['cold']} "
          f"({tally['cold'] / n:.1%}), after the mesh continuation {tally['mesh']} "
          f"({tally['mesh'] / n:.1%}), after the homotopy {tally['homotopy']} "
          f"({tally['homotopy'] / n:.1%}), not at all {tally['failed']} "
          f"({tally['failed'] / n:.1%}); goal 99 % converged: "
          f"{'met' if ok >= 0.99 * n else 'MISSED'} ({ok / n:.1%})")
    for f in failures:
        print("  failure:", f)


if __name__ == "__main__":
    argv = sys.argv[1:]
    if "--terrain" in argv:
        k = argv.index("--terrain")
        TERRAIN["preset"] = argv[k + 1]
        del argv[k:k + 2]
    a = [int(x) for x in argv[:3]]
    picked = {int(x) for x in argv[3].split(",")} if len(argv) > 3 else None
    main(*(a + [200, 100, 0][len(a):]), only=picked)
