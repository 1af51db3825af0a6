"""Design studies: points per second on 2 workers, and what NLP reuse saves.

Run: ``python benchmarks/bench_studies.py [steady points] [optimize points]`` (default
1000 and 20). Measured in this run, wall seconds:

- a steady study: the coupled scale model (towed rear) at eps = 1.5, a Latin hypercube
  over mu0, K and the front CG height; the goal is 1,000 points under 10 minutes on 2
  cores;
- an optimize study: the full-size lane change (N = 60) over the front bias, each
  point solved through one reused NLP per worker, against a fresh build and solve of
  the same points; the goal is a reused point in under half the time of a fresh one.
"""

import os
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

from atvsteer.scenarios import points  # noqa: E402
from atvsteer.scenarios.points import run_point  # noqa: E402
from atvsteer.scenarios.study_run import load_study  # noqa: E402
from atvsteer.studies import Store, run_study  # noqa: E402

STEADY_BASE = """
layout = "coupled"
preset = "scale_model"
speed = 0.2
[sweep]
eps = [1.5]
"""
OCP_BASE = """
layout = "articulated"
preset = "full_size"
speed = 2.0
[path]
kind = "lane_change"
offset = 3.5
length = 30.0
[ocp]
objective = "slip"
intervals = 60
"""


def _study(folder: Path, base: str, design: str):
    (folder / "base.toml").write_text(base)
    (folder / "s.toml").write_text(f'base = "base.toml"\n[design]\n{design}\n')
    return load_study(folder / "s.toml")


def main(n_steady: int, n_opt: int):
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        st = _study(tmp, STEADY_BASE, f'kind = "lhs"\nsamples = {n_steady}\n'
                    '[design.variables]\n"terrain.mu0" = [0.5, 0.9]\n'
                    '"terrain.slip_constant" = [10.0, 20.0]\n"front.cg_height" = [0.08, 0.14]')
        t0 = time.perf_counter()
        run_study(st.tasks, Store(tmp / "steady.sqlite"), run_point, workers=2)
        t = time.perf_counter() - t0
        print(f"steady study: {n_steady} points on 2 workers in {t:.1f} s, "
              f"{n_steady / t:.2f} points/s; goal 1,000 points under 600 s: "
              f"{'met' if t * 1000 / n_steady < 600 else 'MISSED'} "
              f"(projected {t * 1000 / n_steady:.0f} s)", flush=True)
        bias = ", ".join(f"{b:.4f}" for b in [-0.05 + 0.1 * k / max(1, n_opt - 1)
                                              for k in range(n_opt)])
        op = _study(tmp, OCP_BASE, f'kind = "grid"\n[design.variables]\n"front.bias" = [{bias}]')
        t0 = time.perf_counter()
        run_study(op.tasks, Store(tmp / "reuse.sqlite"), run_point, workers=1)
        t_reuse = (time.perf_counter() - t0) / n_opt
        t0 = time.perf_counter()
        for task in op.tasks:
            points._BUILT.clear()  # a fresh build for every point
            run_point(task)
        t_fresh = (time.perf_counter() - t0) / n_opt
        print(f"optimize study: {t_reuse:.2f} s per point with NLP reuse, {t_fresh:.2f} s "
              f"fresh (ratio {t_reuse / t_fresh:.2f}; goal under 0.5: "
              f"{'met' if t_reuse / t_fresh < 0.5 else 'MISSED'})", flush=True)


if __name__ == "__main__":
    args = [int(a) for a in sys.argv[1:]]
    main(*(args + [1000, 20][len(args):]))
