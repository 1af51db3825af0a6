"""The steering response of the three layouts
==========================================

The linearised steering response of the three layouts against speed.

Each layout (full size) is linearised about straight running at several speeds into a
python-control state-space model with named states, inputs and outputs; the script
prints its poles (natural frequency, damping), the steady yaw-rate gain, and plots the
yaw-rate step response of the linear model against the nonlinear simulation of the same
step.

Run: ``python examples/steering_response.py [--quick] [--out DIR]`` (``--quick``: two
speeds instead of five).
"""

import argparse
from pathlib import Path

import atvsteer as atv
from atvsteer.dynamics.io import save_figure
from atvsteer.dynamics.linear import operating_point, step_comparison
from atvsteer.dynamics.plots import subplots

# %%
# The linearisation
# -----------------
# ``main`` linearises each layout about straight running at each speed and draws the
# yaw-rate steps, linear over nonlinear.

def main(out: Path, quick: bool = False) -> list[Path]:
    """Linearise, print the modes, plot step responses into ``out``; return the figure."""
    speeds = [2.0, 8.0] if quick else [1.0, 2.0, 4.0, 6.0, 8.0]
    fig, axes = subplots(1, 3, figsize=(13, 4), sharey=False)
    for ax, layout in zip(axes, ("articulated", "coupled", "single"), strict=True):
        model = atv.build_model(atv.vehicle_from_preset("full_size", layout))
        for k, v0 in enumerate(speeds):
            op = operating_point(model, v0)  # straight running
            lin = atv.linearize(model, op)
            # the slowest moving mode (the articulated vehicle also has a pole at 0: its
            # articulation angle integrates the commanded rate)
            moving = [m for m in atv.modes(lin) if m["block"] == "vehicle" and m["wn"] > 1e-9]
            slowest = min(moving, key=lambda m: m["wn"])
            print(f"{layout:11s} {v0:4.1f} m/s: slowest vehicle mode wn = "
                  f"{slowest['wn']:.3g} rad/s, damping {slowest['damping']:.3g}")
            cmp = step_comparison(model, op, duration=3.0, outputs=("yaw_rate_front",))
            ax.plot(cmp.t, cmp.nonlinear["yaw_rate_front"], "-", color=f"C{k}",
                    label=f"{v0:g} m/s")
            ax.plot(cmp.t, cmp.linear["yaw_rate_front"], "--", color=f"C{k}")
        ax.set_title(f"{layout}: yaw-rate step (linear dashed)")
        ax.set_xlabel("t (s)")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    axes[0].set_ylabel("yaw rate change (rad/s) for a small steering step")
    fig.tight_layout()
    out.mkdir(parents=True, exist_ok=True)
    figure = out / "steering_response.png"
    save_figure(fig, figure)
    return [figure]


# %%
# Run it
# ------
# The figures below are what the script writes (here on its ``--quick`` settings).

if __name__ == "__main__":
    ap = argparse.ArgumentParser(description="The steering response of the three layouts")
    ap.add_argument("--quick", action="store_true", help="fewer speeds")
    ap.add_argument("--out", default="out/examples", help="output folder")
    a = ap.parse_args()
    written = main(Path(a.out), a.quick)  # the gallery shows these files
    for f in written:
        print("wrote", f)
