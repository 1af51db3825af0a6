"""Estimating the ground's friction while steering
===============================================

The full-size articulated vehicle weaves (a sinusoidal articulation rate) across ground
whose friction drops from the plan's mu0 = 0.7 to 0.35 after 6 s, and an extended Kalman
filter and a moving-horizon estimator (``closedloop.estimation``) estimate the state and
mu0 from the measured states and each sprocket's speed and force, with measurement
noise. The script prints how long each took to hold within 10 % of the new friction and
plots both estimates, their two standard deviations and the truth. ``atvsteer mpc``
with an ``[estimator]`` closes the loop on the estimate; ``atvsteer reproduce`` compares
the estimators on hidden ground (``results/estimation/``).

Run: ``python examples/estimation.py [--quick] [--out DIR]`` (``--quick``: 8 s of
driving instead of 12).
"""

import argparse
import math
from pathlib import Path

import numpy as np

from atvsteer.closedloop.estimation import (
    EstimatorOptions,
    make_estimator,
    measured_outputs,
    measured_quantities,
)
from atvsteer.dynamics.io import save_figure
from atvsteer.dynamics.model import build_model
from atvsteer.dynamics.params import vehicle_from_preset, vehicle_with
from atvsteer.dynamics.plots import subplots
from atvsteer.dynamics.simulate import ZohStepper

# %%
# The plant and the estimators
# ----------------------------
# The plant is simulated by IDAS sample by sample (0.1 s); every sample the estimators
# get the measured states and sprocket outputs (their noise half the standard deviations
# the estimators assume) and the inputs of the sample just driven.

DT, CHANGE_S, ICE = 0.1, 6.0, 0.35


def main(out: Path, quick: bool = False) -> list[Path]:
    """Drive, estimate, print the settling times, plot into ``out``; return the figure."""
    plan = vehicle_from_preset("full_size", "articulated")
    model = build_model(plan)
    p_dry, p_ice = model.p_value(plan), model.p_value(vehicle_with(plan, {"terrain.mu0": ICE}))
    options = {kind: EstimatorOptions(kind=kind, parameters=("terrain.mu0",), walk_share=0.3)
               for kind in ("ekf", "mhe")}
    est = {kind: make_estimator(model, plan, o, DT) for kind, o in options.items()}
    _, sd = measured_quantities(plan, model.state_names, options["ekf"])
    outs = [model.index(n) for n in measured_outputs(plan)]
    rng = np.random.default_rng(0)
    x = np.zeros(model.nx)
    x[model.state_names.index("vx")] = 2.0
    u = model.default_inputs(2.0, plan)
    z = np.array(model.solve_z(model.z_guess(x, u, p_dry), x, u, p_dry)).ravel()
    stepper = ZohStepper(model, "idas", 1, rtol=1e-9, atol=1e-10)
    i_rate = model.input_names.index("steer_rate")
    t, prev = [], (None, None)
    mu = {k: [] for k in est}
    sds = {k: [] for k in est}
    for k in range(int(round((8.0 if quick else 12.0) / DT))):
        p = p_dry if k * DT < CHANGE_S else p_ice
        y = np.concatenate([x, np.array(model.dae(x, z, u, p)[2]).ravel()[outs]])
        y = y + 0.5 * sd * rng.normal(size=y.size)
        for kind, e in est.items():
            _, th, rec = e.update(y, *prev, u)
            mu[kind].append(th[0])
            sds[kind].append(rec["est_terrain.mu0_sd"])
        t.append(k * DT)
        u1 = u.copy()
        u1[i_rate] = 0.15 * math.sin(0.6 * k * DT)
        X, Z = stepper.step(x, z, u, DT, p, u1)
        prev, x, z, u = (u, u1), X[-1], Z[-1], u1
    t = np.array(t)
    fig, ax = subplots(figsize=(8, 3.6))
    for kind, color in (("ekf", "tab:blue"), ("mhe", "tab:orange")):
        m, s = np.array(mu[kind]), np.array(sds[kind])
        after = (t >= CHANGE_S) & (np.abs(m - ICE) > 0.1 * ICE)
        last_bad = t[after].max() if after.any() else CHANGE_S
        print(f"{kind.upper()}: mu0 within 10 % of {ICE} from {last_bad + DT - CHANGE_S:.1f} s "
              f"after the change ({2 * (last_bad + DT - CHANGE_S):.1f} m at 2 m/s); at the "
              f"end {m[-1]:.3f} +- {s[-1]:.3f}")
        ax.fill_between(t, m - 2 * s, m + 2 * s, color=color, alpha=0.15, lw=0)
        ax.plot(t, m, color=color, label=f"{kind.upper()} estimate")
    ax.step(t, np.where(t < CHANGE_S, plan.terrain.mu0, ICE), where="post", color="k",
            ls="--", label="the ground's mu0")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("terrain.mu0")
    ax.set_title("Estimating the friction while weaving (2 sd shaded)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    out.mkdir(parents=True, exist_ok=True)
    figure = out / "estimation.png"
    save_figure(fig, figure)
    return [figure]


# %%
# Run it
# ------
# The figure below is what the script writes.

if __name__ == "__main__":
    ap = argparse.ArgumentParser(description="Estimating the ground's friction while steering")
    ap.add_argument("--quick", action="store_true", help="8 s of driving instead of 12")
    ap.add_argument("--out", default="out/examples", help="output folder")
    a = ap.parse_args()
    written = main(Path(a.out), a.quick)  # the gallery shows these files
    for f in written:
        print("wrote", f)
