"""Figures of the paper's cases, drawn like the paper's (axes, quantities, labels).

Each function takes the data of :mod:`scenarios.paper` and returns the figure; none
runs a solver. In a left turn the left track (j = 1) is the inner one, the right
track (j = 2) the outer one.
"""

from __future__ import annotations

import numpy as np

from atvsteer.dynamics.plots import subplots

from .paper import REAR_DRIVES
from .steady_run import steady_force_curves

__all__ = ["draw_fig06", "draw_fig07", "draw_fig08", "draw_fig10", "draw_fig11",
           "draw_fig12", "draw_sensitivity"]


def draw_fig06(d: dict):
    """Front-CG trajectories: articulated (solid) and coupled (dotted), and rear drives."""
    fig, (ax, bx) = subplots(1, 2, figsize=(12, 5.5))
    for k, (delta, r) in enumerate(d["articulated"].items()):
        ax.plot(r["x_front"], r["y_front"], "-", color=f"C{k}",
                label=f"articulated, delta = {delta} deg/s")
        _marks(ax, r, f"C{k}")
    for k, (ts, r) in enumerate(d["coupled"].items()):
        ax.plot(r["x_front"], r["y_front"], ":", color=f"C{k + 3}", lw=2,
                label=f"coupled (towed rear), eps = 1.18, Ts = {ts} s")
        _marks(ax, r, f"C{k + 3}")
    ax.set_title("Fig. 6: turning paths of the front CG (full size, V = 2 m/s, 10 s)")
    for k, (drive, r) in enumerate(d["coupled_drives"].items()):
        bx.plot(r["x_front"], r["y_front"], ["-", "--", ":"][k], color=f"C{k}",
                label=f"coupled, Ts = 2 s, {REAR_DRIVES[drive]}")
        _marks(bx, r, f"C{k}")
    bx.set_title("coupled vehicle, eps = 1.18, Ts = 2 s: the three rear drives")
    for a in (ax, bx):
        a.set_xlabel("X axis (m)")
        a.set_ylabel("Y axis (m)")
        a.set_aspect("equal", adjustable="datalim")
        a.grid(True, alpha=0.3)
        a.legend(fontsize=7, loc="upper left")
    return fig


def _marks(ax, r, color):
    """Dots every 2 s along a path (the paper marks times on its paths)."""
    idx = [int(np.argmin(np.abs(r.t - t))) for t in np.arange(2.0, r.t[-1] + 1e-9, 2.0)]
    ax.plot(r["x_front"][idx], r["y_front"][idx], ".", color=color, ms=5)


def _steering_done(ax, t, label, y, color):
    ax.axvline(t, color=color, lw=0.8, ls="-.")
    ax.text(t, y, f" {label} steering completed", fontsize=7, color=color, rotation=90,
            va="bottom")


def _front_tracks_against_time(d: dict, prefix: str, names: tuple[str, str]):
    """Front unit's outer and inner track quantity ``prefix + side`` against time.

    Articulated (solid) and coupled with each rear drive, with the ends of steering
    marked.
    """
    fig, ax = subplots(figsize=(8, 5.5))
    a = d["articulated"]
    ax.plot(a.t, a[f"{prefix}right"], "-", color="C0", lw=2,
            label=f"articulated {names[0]}")
    ax.plot(a.t, a[f"{prefix}left"], "-", color="C1", lw=1, label=f"articulated {names[1]}")
    styles = {"free": "--", "differential": ":", "tracks": "-."}
    for drive, c in d["coupled"].items():
        lw = 1.6 if drive == "free" else 0.9
        ax.plot(c.t, c[f"{prefix}right"], styles[drive], color="C3", lw=lw,
                label=f"coupled {names[0]}, {REAR_DRIVES[drive]}")
        ax.plot(c.t, c[f"{prefix}left"], styles[drive], color="C2", lw=lw,
                label=f"coupled {names[1]}, {REAR_DRIVES[drive]}")
    low = ax.get_ylim()[0]
    _steering_done(ax, d["matched_zeta_deg"] / 4.0, "articulated", low, "C0")
    _steering_done(ax, 2.0, "coupled", low, "C3")
    ax.set_xlabel("Time t (s)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    return fig, ax


def draw_fig07(d: dict):
    """Tractive forces F1/G (inner), F2/G (outer) of the front unit against time."""
    fig, ax = _front_tracks_against_time(d, "FG_front_", ("F2/G (outer)", "F1/G (inner)"))
    ax.axhline(0, color="k", lw=0.5)
    ax.set_ylabel("non-dimensional tractive force F/G (-)")
    ax.set_title(f"Fig. 7: tractive forces, V = 2 m/s, l/(l+l') = 0.5, G'/G = 1 "
                 f"(articulated held at {d['matched_zeta_deg']:.2f} deg; its F1/G = F2/G)",
                 fontsize=9)
    return fig


def draw_fig08(d: dict):
    """Mean track slip speeds of the front unit's tracks against time."""
    fig, ax = _front_tracks_against_time(d, "slip_speed_front_", ("outer track",
                                                                   "inner track"))
    ax.set_ylabel("slip velocity of track (m/s), mean over the road wheels")
    ax.set_title("Fig. 8: slip velocity of the front unit's tracks, V = 2 m/s", fontsize=9)
    return fig


def draw_fig10(d: dict):
    """F1/G (inner) and F2/G (outer) of the front unit against R/L, steady turning."""
    fig, (ax, bx) = subplots(1, 2, figsize=(13, 7))
    series = [("articulated", d["articulated"], "C0", "-")]
    series += [(f"coupled, {REAR_DRIVES[k]}", rows, f"C{i + 1}", "-")
               for i, (k, rows) in enumerate(d["coupled"].items())]
    series.append(("single", d["single"], "C4", "-"))
    for label, rows, color, _ in series:
        good = steady_force_curves(ax, label, rows, color)
        rl = [r["R_over_L"] for r in good]
        sp = np.array([r["slip_power_per_weight"] for r in good])
        bx.plot(rl, sp * 1e3, "-o", ms=3, color=color, label=label)
    ax.axhline(0, color="k", lw=0.5)
    ax.set_xlim(0, 5)
    ax.set_ylim(-0.45, 0.45)
    ax.set_xlabel("Non-dimensional turning radius (R/L)")
    ax.set_ylabel("Tractive force F/G (-)")
    ax.set_title("Fig. 10: scale model, V = 0.2 m/s, G'/G = 1, l/(l+l') = 0.5 "
                 "(open circles: unstable steady turn)", fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=6, ncol=2, loc="upper center", bbox_to_anchor=(0.5, -0.12))
    bx.set_xlim(0, 12)
    bx.set_xlabel("Non-dimensional turning radius (R/L)")
    bx.set_ylabel("slip power / total weight (mW/N = mm/s)")
    bx.set_title("slip power per unit weight at the same steady turns", fontsize=9)
    bx.grid(True, alpha=0.3)
    bx.legend(fontsize=7)
    return fig


def draw_fig11(d: dict):
    """Paths of both CGs, scale model, 3.6 deg/s, 15 s."""
    r = d["result"]
    fig, ax = subplots(figsize=(6, 6))
    ax.plot(r["x_front"], r["y_front"], "-", label="front unit CG")
    ax.plot(r["x_rear"], r["y_rear"], "--", label="rear unit CG")
    for t in (0.0, 15.0):
        k = int(np.argmin(np.abs(r.t - t)))
        ax.plot([r["x_front"][k], r["x_rear"][k]], [r["y_front"][k], r["y_rear"][k]],
                "k-o", ms=3, lw=0.8)
    ax.set_xlabel("X axis (m)")
    ax.set_ylabel("Y axis (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend()
    ax.set_title("Fig. 11: V = 0.2 m/s, delta = 3.6 deg/s, G'/G = 1 (theoretical)", fontsize=9)
    return fig


def draw_fig12(d: dict):
    """Sprocket forces F/G of the front and rear units against time, 1.8 and 3.6 deg/s."""
    fig, ax = subplots(figsize=(8, 5.5))
    for k, (delta, r) in enumerate(d["runs"].items()):
        ff = (r["FG_front_left"] + r["FG_front_right"]) / 2
        fr = (r["FG_rear_left"] + r["FG_rear_right"]) / 2
        ax.plot(r.t, ff, "-", color=f"C{k}", label=f"front, delta = {delta} deg/s")
        ax.plot(r.t, fr, "--", color=f"C{k}", label=f"rear, delta = {delta} deg/s")
    ax.axhline(0, color="k", lw=0.5)
    ax.set_xlabel("Time t (s)")
    ax.set_ylabel("tractive force F/G (-) (each track, = by the differential)")
    ax.set_title("Fig. 12: V = 0.27 m/s, l/(l+l') = 0.5, G'/G = 1", fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend()
    return fig


def draw_sensitivity(table: list[dict], metrics: dict[str, str]):
    """Tornado chart: each metric's value at the low and high value of each parameter."""
    names = list(metrics)
    ncol = 4
    nrow = -(-len(names) // ncol)
    fig, grid = subplots(nrow, ncol, figsize=(4.2 * ncol, 3.6 * nrow), squeeze=False)
    axes = grid.ravel()
    for extra in axes[len(names):]:
        extra.set_visible(False)
    axes = axes[:len(names)]
    params = [r for r in table if r["parameter"] != "baseline"]
    base = next(r for r in table if r["parameter"] == "baseline")
    labels = sorted({r["parameter"] for r in params}, key=lambda p: [r["parameter"]
                    for r in params].index(p))
    for ax, m in zip(axes, names, strict=True):
        for i, p in enumerate(labels):
            rows = [r for r in params if r["parameter"] == p]
            for r in rows:
                color = "C0" if r["level"] == "low" else "C3"
                ax.barh(i, r[m] - base[m], left=base[m], color=color, alpha=0.7, height=0.6)
                ax.text(r[m], i, f" {r['value_label']}", va="center", fontsize=6)
        ax.axvline(base[m], color="k", lw=1)
        ax.set_yticks(range(len(labels)), labels)
        ax.set_title(metrics[m], fontsize=8)
        ax.grid(True, axis="x", alpha=0.3)
    fig.suptitle("Sensitivity to the assumed parameters (blue: low value, red: high; "
                 "black line: defaults)", fontsize=9)
    return fig
