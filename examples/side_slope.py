"""Turning on a side slope
========================

The articulated vehicle and the single unit turning uphill and downhill on a side slope.

Both (full size, 2 m/s) start straight across a 15-degree side slope, the ground rising
to their left (``GroundParams(cross_slope=15.0)``, docs/model.md section 4a), and turn a
quarter turn uphill (left) or downhill (right): the articulated vehicle holds its joint
at 25 degrees, the single unit the speed ratio of the same steady radius on level
ground. The script prints each run's smallest lift-off margin (1 - the largest
load-transfer ratio of a unit) and plots it against the heading turned: the question
of Gibson, Elliott and Persson (1971), whether frame steering lowers the side-slope
stability turning uphill. ``atvsteer reproduce`` asks it on two grounds with the
coupled vehicle as well (``results/slopes/``).

Run: ``python examples/side_slope.py [--quick] [--out DIR]`` (``--quick``: the same
runs; they take seconds).
"""

import argparse
from pathlib import Path

import numpy as np

from atvsteer.dynamics.io import save_figure
from atvsteer.dynamics.model import build_model
from atvsteer.dynamics.plots import subplots
from atvsteer.studies import sideslope as slopes

# %%
# The runs
# --------
# ``main`` makes each vehicle on the slope (one model per vehicle: the cross slope is a
# parameter), runs the three manoeuvres and draws the lift-off margin.

def main(out: Path, quick: bool = False) -> list[Path]:
    """Run the manoeuvres, print the margins, plot them into ``out``; return the figure."""
    fig, axes = subplots(1, 2, figsize=(11, 4), sharey=True)
    for k, layout in enumerate(("articulated", "single")):
        model = build_model(slopes.vehicle_of(layout, "hard", cross_slope=15.0))
        value, radius = slopes.turn_input(layout, "hard")
        p = model.p_value()
        runs = {kind: slopes.maneuver(model, p, kind, value, radius)
                for kind in ("straight", "uphill", "downhill")}
        print(f"{layout:11s}: smallest lift-off margin straight "
              f"{runs['straight']['min_liftoff_margin']:.3f}, uphill "
              f"{runs['uphill']['min_liftoff_margin']:.3f}, downhill "
              f"{runs['downhill']['min_liftoff_margin']:.3f}")
        for ax, kind in zip(axes, ("uphill", "downhill"), strict=True):
            c = runs[kind]["run"].columns
            units = [n.removeprefix("load_transfer_") for n in c
                     if n.startswith("load_transfer_")]
            margin = 1 - np.max([c[f"load_transfer_{u}"] for u in units], axis=0)
            ax.plot(np.degrees(np.abs(c["theta"])), margin, color=f"C{k}", label=layout)
            ax.axhline(runs["straight"]["min_liftoff_margin"], color=f"C{k}", ls=":")
            ax.set_title(f"turning {kind} on a 15-degree side slope")
            ax.set_xlabel("heading turned (deg)")
            ax.grid(True, alpha=0.3)
    axes[0].set_ylabel("lift-off margin 1 - LTR (-)")
    axes[0].legend(fontsize=8, title="dotted: straight", title_fontsize=8)
    out.mkdir(parents=True, exist_ok=True)
    figure = out / "side_slope.png"
    save_figure(fig, figure)
    return [figure]


# %%
# Run it
# ------
# The figure below is what the script writes.

if __name__ == "__main__":
    ap = argparse.ArgumentParser(description="Turning on a side slope")
    ap.add_argument("--quick", action="store_true", help="the same runs (they are quick)")
    ap.add_argument("--out", default="out/examples", help="output folder")
    a = ap.parse_args()
    written = main(Path(a.out), a.quick)  # the gallery shows these files
    for f in written:
        print("wrote", f)
