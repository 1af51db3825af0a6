"""Figures of a mission design: its sensitivities and tasks' shares, its Pareto front.

Each function takes results (:class:`~ocp.mission.MissionResult`) and returns the
figure; none runs a solver.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from atvsteer.dynamics.plots import subplots

from .mission import SECOND_OBJECTIVES, SIZING_KEYS, MissionResult

__all__ = ["plot_design", "plot_pareto"]


def plot_design(result: MissionResult, title: str = ""):
    """The design against its bounds, each task's share and the active bounds' worth.

    Left: each design variable's optimum (dot) and start (open circle) as a share of its
    range; middle: each task's share of the mission's objective; right: what a unit of
    each active bound or limit is worth (d objective / d bound).
    """
    fig, (ax, bx, cx) = subplots(1, 3, figsize=(13, 4.2))
    sens = [r for r in result.sensitivities if "lower" in r]
    keys = [r["key"] for r in sens]
    ys = range(len(keys))
    for y, r in zip(ys, sens, strict=True):
        span = r["upper"] - r["lower"]
        ax.plot([0, 1], [y, y], color="0.8", lw=6, solid_capstyle="butt")
        ax.plot((r["value"] - r["lower"]) / span, y, "o", color="C0",
                label="optimum" if y == 0 else None)
        ax.plot((result.start[r["key"]] - r["lower"]) / span, y, "o", mfc="none",
                color="C3", label="start" if y == 0 else None)
        ax.annotate(f"{r['value']:.4g}", ((r["value"] - r["lower"]) / span, y),
                    textcoords="offset points", xytext=(0, 7), ha="center", fontsize=7)
    ax.set_yticks(list(ys), [k + (f" ({SIZING_KEYS[k]})" if k in SIZING_KEYS else "")
                             for k in keys], fontsize=8)
    ax.set_xlim(-0.05, 1.05)
    ax.set_ylim(-0.7, max(len(keys) - 0.3, 0.7))
    ax.set_xlabel("position in its range (0: min, 1: max)")
    ax.set_title("design variables", fontsize=10)
    if keys:
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.18), ncol=2)
    names = list(result.shares)
    bx.barh(range(len(names)), [result.shares[n] for n in names], color="C1")
    bx.set_yticks(range(len(names)), names, fontsize=8)
    bx.set_xlabel("share of the mission's objective")
    bx.set_title("tasks", fontsize=10)
    act = [r for r in result.sensitivities if r["active"]]
    if act:
        cx.barh(range(len(act)), [r["d_objective_d_bound"] for r in act], color="C2")
        cx.set_yticks(range(len(act)), [f"{r['key']} ({r['bound']})" for r in act],
                      fontsize=8)
        cx.axvline(0, color="k", lw=0.8)
    else:
        cx.text(0.5, 0.5, "no bound or limit is active", ha="center", va="center",
                transform=cx.transAxes, fontsize=9)
        cx.set_yticks([])
    cx.set_xlabel("d objective / d bound (per unit of the key)")
    cx.set_title("active bounds and limits", fontsize=10)
    for a in (ax, bx, cx):
        a.grid(True, axis="x", alpha=0.3)
    fig.suptitle(title or "Mission design", fontsize=11)
    return fig


def plot_pareto(result: MissionResult, front: Sequence[MissionResult], second: str,
                title: str = ""):
    """The mission's objective against the second objective's bound, over the front.

    The optimum of the mission alone is the starred point; a bound at which no design
    was found (the solve failed) is a dotted line, not a point.
    """
    fig, ax = subplots(figsize=(6.5, 4.5))
    ok = [f for f in front if f.success]
    bad = [f for f in front if not f.success]
    if ok:
        ax.plot([f.solver["second"] for f in ok], [f.objective for f in ok], "o-",
                color="C0", label="front (epsilon constraint)")
    for k, f in enumerate(bad):  # a failed solve's last iterate is no design: its bound only
        ax.axvline(f.solver.get("second_bound", f.solver["second"]), ls=":", color="C3",
                   label=f"no design found ({f.solver.get('status', '?')})" if k == 0
                   else None)
    x0 = result.design.get(second, math.nan)
    if math.isfinite(x0):
        ax.plot([x0], [result.objective], "*", ms=12, color="C1",
                label="optimum of the mission alone")
    unit = SIZING_KEYS.get(second, "kg" if second == "mass" else "")
    ax.set_xlabel(f"{SECOND_OBJECTIVES.get(second, second)}" + (
        "" if second in SECOND_OBJECTIVES else f" ({unit})"))
    ax.set_ylabel("mission objective (weighted, scaled)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title or "Pareto front", fontsize=10)
    return fig
