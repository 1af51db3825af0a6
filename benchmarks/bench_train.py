"""The three-unit train against the two-unit articulated vehicle: solve and simulate costs.

Issue 34's goals, measured in one run on this machine (ratios printed):

1. the full-size lane change (3.5 m over 30 m at 2 m/s, slip objective) at N = 100
   intervals, each vehicle from its own pure-pursuit baseline: converged or not,
   iterations, and the IPOPT time per iteration, train over two-unit (goal: at most
   1.6);
2. a 12 s simulation of the paper's ramp (4 deg/s held at 20 deg) of each, on the
   model's compiled code (waited for): the wall time, train over two-unit (for scale;
   the two-unit model's functions are the same bytes as before the chain model);
3. with ``--against PYTHON``: the two-unit vehicle's solve (per iteration) and simulate
   times of this checkout against another version's, ``PYTHON`` being an interpreter
   with that version installed (say the commit before the chain model, in a worktree
   and a venv of its own); the same two measurements run in both, alternately, and the
   ratios are printed (goal: within 1.05).

Each solve is repeated ``--repeat`` times (default 3) and the fastest kept (the machines
are shared). The stage derivatives are compiled once per vehicle before the first solve
(the compile cache), so the timings are the solver's.

Run: ``python benchmarks/bench_train.py [--intervals 100] [--repeat 3] [--against PY]``.
"""

import argparse
import json
import math
import subprocess
import sys
import time
import tomllib

from atvsteer.dynamics import build_model
from atvsteer.dynamics.programs import ramp_hold
from atvsteer.dynamics.simulate import simulate
from atvsteer.ocp.solver import solve
from atvsteer.scenarios.loader import parse_scenario
from atvsteer.scenarios.ocp_run import problem_from_scenario

LANE = """
layout = "{layout}"
preset = "full_size"
speed = 2.0
[path]
kind = "lane_change"
offset = 3.5
length = 30.0
[ocp]
objective = "slip"
intervals = {n}
"""


def _solve(layout: str, n: int, repeat: int) -> dict:
    s = parse_scenario(tomllib.loads(LANE.format(layout=layout, n=n)), layout)
    pr, tr, _ = problem_from_scenario(s)
    model = build_model(s.vehicle)
    best = None
    for _ in range(repeat):
        res = solve(pr, tr, model=model)
        sm = res.summary
        per = sm["solve_wall_time_s"] / max(sm["iterations"], 1)
        row = {"success": res.success, "status": sm["status"], "iterations": sm["iterations"],
               "solve_s": sm["solve_wall_time_s"], "per_iter_ms": 1e3 * per,
               "objective": sm["objective"]["value_resim"]}
        if best is None or row["per_iter_ms"] < best["per_iter_ms"]:
            best = row
    return best


def _simulate(layout: str, repeat: int) -> float:
    s = parse_scenario({"layout": layout, "preset": "full_size", "speed": 2.0}, layout)
    m = build_model(s.vehicle)
    prog = ramp_hold(m, 2.0, math.radians(4), math.radians(20))
    t0 = time.perf_counter()  # the model's code compiles in the background: wait for it
    while simulate(m, prog, 12.0, 0.05).stats.get("model_code") != "compiled":
        if time.perf_counter() - t0 > 600:
            raise RuntimeError(f"{layout}: the model's code did not compile in 600 s")
        time.sleep(2.0)
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        run = simulate(m, prog, 12.0, 0.05)
        times.append(time.perf_counter() - t)
        assert run.success
    return min(times)


def _two_unit(python: str, intervals: int, repeat: int) -> dict:
    """The two-unit measurements of item 3 in the interpreter ``python`` (a subprocess)."""
    out = subprocess.run([python, __file__, "--two-unit-json", "--intervals", str(intervals),
                          "--repeat", str(repeat)], check=True, capture_output=True,
                         text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--intervals", type=int, default=100)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--against", metavar="PYTHON", default=None)
    ap.add_argument("--two-unit-json", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.two_unit_json:  # item 3's measurements in this interpreter, as one JSON line
        r = _solve("articulated", a.intervals, a.repeat)
        print(json.dumps({"per_iter_ms": r["per_iter_ms"], "iterations": r["iterations"],
                          "objective": r["objective"],
                          "simulate_s": _simulate("articulated", 2 * a.repeat)}))
        return
    if a.against:
        runs: dict[str, list[dict]] = {"this": [], "other": []}
        for _ in range(2):  # alternately, so both see the same load
            runs["this"].append(_two_unit(sys.executable, a.intervals, a.repeat))
            runs["other"].append(_two_unit(a.against, a.intervals, a.repeat))
        best = {k: {m: min(r[m] for r in v) for m in ("per_iter_ms", "simulate_s")}
                for k, v in runs.items()}
        same = {(r["iterations"], r["objective"]) for v in runs.values() for r in v}
        print(f"two-unit, this / other version: solve per iteration "
              f"{best['this']['per_iter_ms']:.2f} / {best['other']['per_iter_ms']:.2f} ms = "
              f"{best['this']['per_iter_ms'] / best['other']['per_iter_ms']:.3f}; simulate "
              f"{best['this']['simulate_s']:.3f} / {best['other']['simulate_s']:.3f} s = "
              f"{best['this']['simulate_s'] / best['other']['simulate_s']:.3f} (goal within "
              f"1.05); the same iterations and objective in both: {len(same) == 1}")
    rows = {lay: _solve(lay, a.intervals, a.repeat) for lay in ("articulated", "train")}
    for lay, r in rows.items():
        print(f"{lay:12s} N = {a.intervals}: {r['status']}, {r['iterations']} iterations, "
              f"{r['solve_s']:.2f} s, {r['per_iter_ms']:.1f} ms per iteration, "
              f"objective {r['objective']:.4g}")
    ratio = rows["train"]["per_iter_ms"] / rows["articulated"]["per_iter_ms"]
    print(f"per-iteration ratio train / two-unit: {ratio:.2f} (goal <= 1.6); "
          f"train converged from its baseline: {rows['train']['success']}")
    sims = {lay: _simulate(lay, a.repeat) for lay in ("articulated", "train")}
    print(f"simulate 12 s: two-unit {sims['articulated']:.3f} s, train {sims['train']:.3f} s, "
          f"ratio {sims['train'] / sims['articulated']:.2f}")


if __name__ == "__main__":
    main()
