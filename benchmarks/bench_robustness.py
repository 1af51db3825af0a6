"""Benchmark: a 200-sample tracking Monte Carlo on 2 worker processes.

Plans the lane change of ``scenarios/cases/track_lane_change.toml`` once, then drives
its 200 samples (open loop, LQR, pure pursuit each) on a local process pool of two
workers and on one process for the first 10 samples, and prints the wall times and
the speed-up. Run: ``.venv/bin/python benchmarks/bench_robustness.py [samples]``.
"""

import sys
import tempfile
import time
from pathlib import Path

from atvsteer.scenarios.points import run_point  # noqa: E402
from atvsteer.scenarios.track_run import load_track, plan_job, robustness_tasks, summarise
from atvsteer.studies.robustness import run_robustness

CASE = Path(__file__).resolve().parents[1] / "scenarios" / "cases" / "track_lane_change.toml"


def main() -> None:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 200
    job = load_track(CASE)
    t0 = time.perf_counter()
    res = plan_job(job)
    t_plan = time.perf_counter() - t0
    tasks = robustness_tasks(job, res.reference)[:n]
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        run_robustness(tasks[:10], Path(tmp) / "one", run_point, workers=1)
        t_one = (time.perf_counter() - t0) / 10
        t0 = time.perf_counter()
        rows = run_robustness(tasks, Path(tmp) / "two", run_point, workers=2)
        t_two = time.perf_counter() - t0
    ok = sum(r["status"] == "ok" for r in rows)
    print(f"plan + LQR gains + nominal tracking: {t_plan:.1f} s")
    print(f"one process: {t_one:.2f} s per sample (3 strategies)")
    print(f"{n} samples on 2 workers: {t_two:.1f} s ({t_two / n:.2f} s per sample, "
          f"speed-up {t_one * n / t_two:.2f}x over one process), {ok} ok")
    for r in summarise(rows, job.truth.tolerance):
        print(f"  {r['strategy']:13s} violation rate {r['violation_rate']:.1%}, p95 peak "
              f"|e_y| {r['p95_max_abs_e_y_m']:.4f} m")


if __name__ == "__main__":
    main()
