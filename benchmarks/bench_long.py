"""Long simulations: what a user waits for, with output every 0.05 s against every 1 s.

Run: ``python benchmarks/bench_long.py [duration_s]`` (default 3600; needs the
``[parquet]`` extra). The Fig. 11 case (scale model, 3.6 deg/s up to the joint stop,
then held), as whole ``atvsteer simulate`` processes with ``sample_dt`` 1 s and 0.05 s
(CSV), and 0.05 s with ``--format parquet``, best of 3 each, the compiled model code
in a private cache filled by a first run. It prints each run's wall time, its
real-time factor, the simulator's own part (``wall_time_s`` of ``summary.json``), and
the ratios to the 1 s run. Goals: issue 21, at least 2,000 times real time with
output every 0.05 s within 1.5 times the 1 s run (out of reach with CSV: its
formatting alone takes 1.1 s, docs/guide/speed.md); issue 32, the same 2,000 times
with the Parquet output.
"""

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).parents[1]
CASE = ROOT / "scenarios" / "cases" / "fig11_articulated.toml"


def scenario(folder: Path, duration: float, dt: float) -> Path:
    text = CASE.read_text()
    lines = [ln for ln in text.splitlines() if not ln.startswith(("duration", "sample_dt"))]
    first = next(i for i, ln in enumerate(lines) if ln.startswith("["))
    lines[first:first] = [f"duration = {duration}", f"sample_dt = {dt}"]
    path = folder / f"long_{dt:g}.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


def run(cmd: list[str], env: dict) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, env=env, capture_output=True)
    return time.perf_counter() - t0


def main():
    duration = float(sys.argv[1]) if len(sys.argv) > 1 else 3600.0
    exe = str(Path(sys.executable).with_name("atvsteer"))
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        env = {**os.environ, "ATVSTEER_CACHE": str(tmp / "cache"), "OMP_NUM_THREADS": "1"}
        rows = {}
        for dt, fmt in ((1.0, "csv"), (0.05, "csv"), (0.05, "parquet")):
            sc = scenario(tmp, duration, dt)
            cmd = [exe, "simulate", str(sc), "--quiet", "--format", fmt]
            run([*cmd, "--out", str(tmp / "warm")], env)
            while list((tmp / "cache").glob(".*.building")):  # the background build
                time.sleep(0.5)
            best, sim = float("inf"), float("nan")
            for k in range(3):
                out = tmp / f"out_{dt:g}_{fmt}_{k}"
                wall = run([*cmd, "--out", str(out)], env)
                if wall < best:
                    best = wall
                    sim = json.loads((out / "summary.json").read_text())["wall_time_s"]
            rows[(dt, fmt)] = best
            print(f"output every {dt:g} s, {fmt}: whole process {best:.2f} s "
                  f"({duration / best:,.0f} times real time), of which simulate {sim:.3f} s")
        base = rows[(1.0, "csv")]
        for fmt in ("csv", "parquet"):
            wall = rows[(0.05, fmt)]
            print(f"0.05 s {fmt} over 1 s output: {wall / base:.2f} (goal at most 1.5); "
                  f"real-time factor {duration / wall:,.0f} (goal at least 2,000)")


if __name__ == "__main__":
    main()
