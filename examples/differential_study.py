"""A differential design study: the front bias
===========================================

A differential design study: the front differential's bias of the articulated vehicle.

The scale model ramps its articulation at 3.6 deg/s to 30 deg at 0.2 m/s (the paper's
Fig. 11 manoeuvre, held), for front differential biases b from -0.1 to 0.1 (b = 0: the
paper's open differential, equal sprocket forces). Each point is a simulation, run by
the study machinery (a resumable SQLite store, a process pool); the figure shows the
slip and sprocket energies, the front unit's peak sprocket forces and the smallest
road-wheel load against b.

Run: ``python examples/differential_study.py [--quick] [--out DIR] [--workers N]``
(``--quick``: 3 biases instead of 9).
"""

import argparse
import math
from pathlib import Path

import numpy as np

import atvsteer as atv
from atvsteer.dynamics.io import save_figure
from atvsteer.studies.plots import plot_metric

BASE = {"layout": "articulated", "preset": "scale_model", "duration": 12.0, "speed": 0.2,
        "sample_dt": 0.05, "steering": {"rate": 3.6, "hold": 30.0}}
METRICS = ["slip_energy_J", "sprocket_energy_J", "peak_sprocket_force_N.F_front_left",
           "peak_sprocket_force_N.F_front_right", "min_load_N"]


# %%
# The study
# ---------
# ``main`` runs the bias design through the study store and its runners, then draws
# the metrics against the bias.

def main(out: Path, quick: bool = False, workers: int = 1) -> list[Path]:
    """Run the bias study into ``out`` and write its figure; return the figure's path."""
    biases = np.linspace(-0.1, 0.1, 3 if quick else 9).round(4).tolist()
    design = atv.Design("grid", {"front.bias": biases})
    tasks = atv.study_tasks(BASE, design)
    out.mkdir(parents=True, exist_ok=True)
    store = atv.Store(out / "bias_study.sqlite")  # a rerun only runs missing points
    try:
        atv.run_study(tasks, store, atv.run_point, workers=workers)
        rows = store.rows()
    finally:
        store.close()
    for r in sorted(rows, key=lambda r: r["point"]["front.bias"]):
        m = r["metrics"]
        print(f"b = {r['point']['front.bias']:+.3f}: {r['status']}, slip energy "
              f"{m.get('slip_energy_J', math.nan):.3f} J, front sprocket peaks "
              f"{m.get('peak_sprocket_force_N.F_front_left', math.nan):.1f} N (left), "
              f"{m.get('peak_sprocket_force_N.F_front_right', math.nan):.1f} N (right)")
    figure = out / "differential_study.png"
    fig = plot_metric(rows, "front.bias", METRICS)
    fig.suptitle("Scale model, articulation ramp to 30 deg: front differential bias")
    fig.tight_layout()
    save_figure(fig, figure)
    return [figure]


# %%
# Run it
# ------
# The figures below are what the script writes (here on its ``--quick`` settings).

if __name__ == "__main__":
    ap = argparse.ArgumentParser(description="A differential design study: the front bias")
    ap.add_argument("--quick", action="store_true", help="fewer points")
    ap.add_argument("--out", default="out/examples", help="output folder")
    ap.add_argument("--workers", type=int, default=1, help="worker processes")
    a = ap.parse_args()
    written = main(Path(a.out), a.quick, a.workers)  # the gallery shows these files
    for f in written:
        print("wrote", f)
