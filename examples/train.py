"""A train of three tracked units
==============================

Optimal steering of a train of three units joined by two steered joints, from Python.

The registered ``train`` structure (three full-size units, each joint the paper's; an
assumption, see ``docs/model.md`` section 5a) changes lane by 3.5 m over 30 m at 2 m/s
inside a +-0.1 m corridor with the least track slip energy, steered by one commanded
rate per joint, its rear joint given a slower servo than its front one
(``ArticulationOptions.joint_bounds``). The script prints the solver's account and the
rear unit's largest offset from the path, and writes the figure of every unit's path
(the optimiser's nodes of the front CG over the independent re-simulation).

Run: ``python examples/train.py [--quick] [--out DIR]`` (``--quick``: 30 intervals
instead of 100).
"""

import argparse
import math
from pathlib import Path

import numpy as np

import atvsteer as atv
from atvsteer.dynamics.io import save_figure
from atvsteer.ocp.plots import plot_ocp_path

# %%
# The problem and its solution
# ----------------------------
# ``main`` states the train's problem (its rear joint's rate bound its own), solves it by
# direct multiple shooting and writes the path figure.

def main(out: Path, quick: bool = False) -> list[Path]:
    """Solve the train's lane change and write its figure into ``out``; return its path."""
    vehicle = atv.vehicle_from_preset("full_size", "train")
    path = atv.lane_change(3.5, 30.0)
    options = atv.ArticulationOptions(joint_bounds={"joint2": {"rate_max": math.radians(1.0)}})
    problem = atv.Problem(vehicle, path, speed=2.0, objective={"slip": 1.0}, tolerance=0.1,
                          options=options)
    result = atv.solve(problem, atv.MultipleShooting(intervals=30 if quick else 100))
    sm = result.summary
    print(f"{sm['status']}: {sm['solver_status']} after {sm['iterations']} iterations; "
          f"controls {', '.join(sm['controls'])}; slip energy {sm['optimal']['slip']:.1f} J "
          f"against {sm['baseline']['slip']:.1f} J for the baseline controller")
    if not result.success:
        raise SystemExit("the solver did not converge: " + sm["status"])
    r = result.resim
    s, e = path.to_frenet(r["x_rear"], r["y_rear"])
    inside = (s > 0) & (s < path.length)
    print(f"the rear unit's CG keeps within {np.max(np.abs(e[inside])):.3f} m of the path; "
          f"the rear joint's rate stays within "
          f"{math.degrees(np.max(np.abs(result['u_steer_rate2']))):.2f} deg/s (its bound: 1)")
    out.mkdir(parents=True, exist_ok=True)
    figure = out / "train_path.png"
    save_figure(plot_ocp_path(result, path, problem.tolerance, "Train of three units, "
                              "lane change, minimal slip"), figure)
    return [figure]


# %%
# Run it
# ------
# The figure below is what the script writes (here on its ``--quick`` settings).

if __name__ == "__main__":
    ap = argparse.ArgumentParser(description="Optimal steering of a train of three units")
    ap.add_argument("--quick", action="store_true", help="coarser grid")
    ap.add_argument("--out", default="out/examples", help="output folder")
    a = ap.parse_args()
    written = main(Path(a.out), a.quick)  # the gallery shows this file
    for f in written:
        print("wrote", f)
