"""Optimal steering of a lane change
=================================

Optimal steering of a lane change, from Python.

The full-size articulated vehicle changes lane by 3.5 m over 30 m at 2 m/s inside a
+-0.1 m corridor, with the least track slip energy. The script states the problem,
solves it by direct multiple shooting, prints the solver's account and writes the path
figure (the optimiser's nodes over the independent re-simulation, the baseline
controller in grey) and an animation.

Run: ``python examples/lane_change.py [--quick] [--out DIR]`` (``--quick``: 30 intervals
instead of 100).
"""

import argparse
from pathlib import Path

import atvsteer as atv
from atvsteer.dynamics.animation import save_animation
from atvsteer.dynamics.io import save_figure
from atvsteer.ocp.plots import plot_ocp_path

# %%
# The problem and its solution
# ----------------------------
# ``main`` states the problem (vehicle, path, speed, objective, corridor), solves it by
# direct multiple shooting and writes the path figure and the animation.

def main(out: Path, quick: bool = False) -> list[Path]:
    """Solve the lane change and write its figures into ``out``; return their paths."""
    vehicle = atv.vehicle_from_preset("full_size", "articulated")
    path = atv.lane_change(3.5, 30.0)
    problem = atv.Problem(vehicle, path, speed=2.0, objective={"slip": 1.0}, tolerance=0.1)
    result = atv.solve(problem, atv.MultipleShooting(intervals=30 if quick else 100))
    sm = result.summary
    print(f"{sm['status']}: {sm['solver_status']} after {sm['iterations']} iterations; "
          f"slip energy {sm['optimal']['slip']:.1f} J against {sm['baseline']['slip']:.1f} J "
          f"for the baseline controller; re-simulation within {sm['resim_error_m']:.1e} m "
          "of the nodes")
    if not result.success:
        raise SystemExit("the solver did not converge: " + sm["status"])
    out.mkdir(parents=True, exist_ok=True)
    figure = out / "lane_change_path.png"
    fig = plot_ocp_path(result, path, problem.tolerance, "Lane change, minimal slip")
    save_figure(fig, figure)
    gif = out / "lane_change.gif"
    save_animation({"optimal": result.resim}, {"optimal": vehicle}, gif,
                   corridor=(path, problem.tolerance), title="Lane change, minimal slip")
    return [figure, gif]


# %%
# Run it
# ------
# The figures below are what the script writes (here on its ``--quick`` settings).

if __name__ == "__main__":
    ap = argparse.ArgumentParser(description="Optimal steering of a lane change")
    ap.add_argument("--quick", action="store_true", help="coarser grid")
    ap.add_argument("--out", default="out/examples", help="output folder")
    a = ap.parse_args()
    written = main(Path(a.out), a.quick)  # the gallery shows these files
    for f in written:
        print("wrote", f)
