"""The main job's time: ``atvsteer reproduce`` on every core, and what each job costs.

Run: ``python benchmarks/bench_reproduce.py OUT [--workers N] [--serial] [--only NAME]``.
Runs the whole reproduction (or, with ``--only``, one section into an ``OUT`` that holds
an earlier full reproduction) into ``OUT`` (in this process's compile cache: run it on an
empty cache, ``ATVSTEER_CACHE=$(mktemp -d)``, for a fresh clone's time) and prints the
wall time, each job's wall time in its worker (the table ``scenarios.reproduce.COSTS`` is
made of), the sum of the jobs' times and its ratio to the wall time (how well the cores
were used). With
``--serial`` it runs again on one worker into ``OUT``-serial and says whether every file
is byte-identical.
"""

import argparse
import filecmp
import json
import time
from pathlib import Path

from atvsteer.scenarios.reproduce import reproduce


def _differ(a: Path, b: Path) -> list[str]:
    files = sorted(str(p.relative_to(a)) for p in a.rglob("*") if p.is_file())
    other = sorted(str(p.relative_to(b)) for p in b.rglob("*") if p.is_file())
    if files != other:
        return sorted(set(files) ^ set(other))
    return [f for f in files if not filecmp.cmp(a / f, b / f, shallow=False)]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--serial", action="store_true")
    ap.add_argument("--only", default=None)
    args = ap.parse_args()
    times: dict[str, float] = {}
    t0 = time.perf_counter()
    reproduce(args.out, workers=args.workers, timings=times, only=args.only)
    wall = time.perf_counter() - t0
    work = sum(times.values())
    print(f"reproduce: {wall:.0f} s wall ({wall / 60:.1f} min); the jobs' own times sum to "
          f"{work:.0f} s, {work / wall:.2f} times the wall time")
    print("COSTS = " + json.dumps({k: round(v, 1) for k, v in sorted(
        times.items(), key=lambda kv: -kv[1])}, indent=4))
    if args.serial:
        serial = args.out.rstrip("/") + "-serial"
        t0 = time.perf_counter()
        reproduce(serial, workers=1)
        print(f"serial: {time.perf_counter() - t0:.0f} s wall; files that differ: "
              f"{_differ(Path(args.out), Path(serial)) or 'none (byte-identical)'}")


if __name__ == "__main__":
    main()
