"""Articulated, single and coupled on one task
===========================================

Articulated against single and coupled vehicles on one task, each steered optimally.

The same lane change (3.5 m over 30 m at 2 m/s, +-0.1 m corridor, least slip) for the
articulated vehicle, the single tracked unit and the tow-pin coupled vehicle with a
towed rear. Each is solved with its own controls (articulation rate; track speed
difference), and the table compares them per unit weight.

Run: ``python examples/compare_layouts.py [--quick] [--out DIR]`` (``--quick``: 30
intervals instead of 60).
"""

import argparse
from pathlib import Path

import atvsteer as atv
from atvsteer.dynamics.io import save_figure
from atvsteer.ocp.plots import plot_compare_paths

# %%
# The comparison
# --------------
# ``main`` states one problem per layout on the same path and compares their optima.

def main(out: Path, quick: bool = False) -> list[Path]:
    """Compare the layouts and write the path figure into ``out``; return its path."""
    path = atv.lane_change(3.5, 30.0)
    vehicles = {"articulated": atv.vehicle_from_preset("full_size", "articulated"),
                "single": atv.vehicle_from_preset("full_size", "single"),
                "coupled_free": atv.vehicle_from_preset("full_size", "coupled",
                                                        rear={"drive": "free"})}
    problems = {name: atv.Problem(v, path, speed=2.0, objective={"slip": 1.0},
                                  tolerance=0.1) for name, v in vehicles.items()}
    cmp = atv.compare(problems, atv.MultipleShooting(intervals=30 if quick else 60),
                      progress=lambda name: print("solving", name))
    print(f"{'layout':14s} {'kind':9s} {'status':14s} {'slip/weight (J/N)':>18s} "
          f"{'peak F/G':>9s}")
    for row in cmp.rows:
        print(f"{row['layout']:14s} {row['kind']:9s} {row['status']:14s} "
              f"{row.get('slip_energy_per_weight_m', float('nan')):18.4f} "
              f"{row.get('peak_FG', float('nan')):9.3f}")
    print("winners:", cmp.winners())
    out.mkdir(parents=True, exist_ok=True)
    figure = out / "compare_layouts_paths.png"
    fig = plot_compare_paths(cmp.results, path, 0.1, "Lane change: every layout's optimum")
    save_figure(fig, figure)
    return [figure]


# %%
# Run it
# ------
# The figures below are what the script writes (here on its ``--quick`` settings).

if __name__ == "__main__":
    ap = argparse.ArgumentParser(description="Articulated, single and coupled on one task")
    ap.add_argument("--quick", action="store_true", help="coarser grid")
    ap.add_argument("--out", default="out/examples", help="output folder")
    a = ap.parse_args()
    written = main(Path(a.out), a.quick)  # the gallery shows these files
    for f in written:
        print("wrote", f)
