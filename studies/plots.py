"""Figures of a study: each metric against one variable, a heat map, a Pareto front.

Each function takes the study's rows (see :class:`studies.store.Store`) and returns
the figure; failed points are drawn as crosses at the bottom of their panel.

Every function returns its figure and takes ``ax=``: the axes to draw into (as many
as its figure has), else it makes a new figure.
"""

from __future__ import annotations

import math

import numpy as np

from atvsteer.dynamics.plots import subplots

__all__ = ["plot_metric", "plot_heatmap", "plot_pareto", "write_study_figures"]


def _num(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def plot_metric(rows, variable: str, metrics: list[str], ax=None):
    """Each metric (a panel each, at most 6) against ``variable``; ok points only."""
    metrics = metrics[:6]
    n = max(1, len(metrics))
    fig, axes = subplots(n, 1, figsize=(7, 2.4 * n + 0.6), sharex=True, squeeze=False, ax=ax)
    for ax, m in zip(axes[:, 0], metrics, strict=False):
        good = [r for r in rows if r["status"] == "ok" and _num(r["metrics"].get(m))
                and _num(r["point"][variable])]
        bad = [r for r in rows if r["status"] != "ok" and _num(r["point"][variable])]
        x = np.array([r["point"][variable] for r in good])
        y = np.array([r["metrics"][m] for r in good])
        order = np.argsort(x)
        ax.plot(x[order], y[order], "o", ms=4, color="C0", label="ok")
        if bad:  # a legend only where there is something to tell apart
            lo = float(np.min(y)) if len(y) else 0.0
            ax.plot([r["point"][variable] for r in bad], [lo] * len(bad), "x", color="C3",
                    label=f"{len(bad)} failed")
            ax.legend(fontsize=7)
        ax.set_ylabel(m, fontsize=8)
        ax.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel(variable)
    return fig


def plot_heatmap(rows, vx: str, vy: str, metric: str, ax=None):
    """``metric`` over two variables (scattered points coloured by value)."""
    fig, ax = subplots(figsize=(6.5, 5), ax=ax)
    good = [r for r in rows if r["status"] == "ok" and _num(r["metrics"].get(metric))]
    if good:
        sc = ax.scatter([r["point"][vx] for r in good], [r["point"][vy] for r in good],
                        c=[r["metrics"][metric] for r in good], s=120, marker="s",
                        cmap="viridis")
        fig.colorbar(sc, ax=ax, label=metric)
    bad = [r for r in rows if r["status"] != "ok"]
    if bad:
        ax.plot([r["point"][vx] for r in bad], [r["point"][vy] for r in bad], "x",
                color="C3", ms=9, label=f"{len(bad)} failed")
        ax.legend(fontsize=7)
    ax.set_xlabel(vx)
    ax.set_ylabel(vy)
    ax.set_title(metric)
    return fig


def pareto_front(points: np.ndarray) -> np.ndarray:
    """Indices of the non-dominated rows of ``points`` (both columns minimised)."""
    keep = []
    for i, p in enumerate(points):
        dominated = np.any(np.all(points <= p, axis=1) & np.any(points < p, axis=1))
        if not dominated:
            keep.append(i)
    return np.array(keep, int)


def plot_pareto(rows, a: str, b: str, ax=None):
    """The ok points in the plane of two metrics, the Pareto front (both minimised)."""
    fig, ax = subplots(figsize=(6.5, 5), ax=ax)
    good = [r for r in rows if r["status"] == "ok" and _num(r["metrics"].get(a))
            and _num(r["metrics"].get(b))]
    P = np.array([[r["metrics"][a], r["metrics"][b]] for r in good]).reshape(-1, 2)
    if len(P):
        ax.plot(P[:, 0], P[:, 1], "o", ms=4, color="0.6", label="design points")
        front = pareto_front(P)
        f = front[np.argsort(P[front, 0])]
        ax.plot(P[f, 0], P[f, 1], "o-", color="C0", ms=5, label="Pareto front")
        ax.legend(fontsize=7)
    ax.set_xlabel(a)
    ax.set_ylabel(b)
    ax.grid(True, alpha=0.3)
    return fig


def write_study_figures(out, rows, variables, metrics, pareto=None, kind="grid") -> None:
    """``study_<variable>.png`` per variable, ``study_heatmap.png``, ``study_pareto.png``.

    No heat map for a ``list`` design: its variables move together, there is no plane.
    """
    from atvsteer.dynamics.io import save_figure

    numeric = [v for v in variables if any(_num(r["point"][v]) for r in rows)]
    for v in numeric:
        save_figure(plot_metric(rows, v, list(metrics)), out / f"study_{v}.png")
    if len(numeric) >= 2 and metrics and kind != "list":
        save_figure(plot_heatmap(rows, numeric[0], numeric[1], metrics[0]),
                    out / "study_heatmap.png")
    if pareto:
        save_figure(plot_pareto(rows, *pareto), out / "study_pareto.png")
