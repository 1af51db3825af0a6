"""Figures of an optimal steering result: the optimiser's nodes over the re-simulation.

Each function takes an :class:`~ocp.solver.OcpResult` (and the path for the corridor)
and returns the figure; none runs a solver. Each takes ``ax=``: the axes to draw into
(as many as its figure has), else it makes a new figure. Lines are the independent re-simulation
of the optimal controls, markers the optimiser's nodes, grey the baseline controller.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np

from atvsteer.dynamics.plots import same_line, subplots, units_in

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from .disturbance import Patch

__all__ = ["shade_patches", "solution_label", "layout_label", "plot_ocp_path",
           "plot_ocp_controls",
           "plot_ocp_forces", "plot_ocp_slip",
           "plot_compare_paths", "plot_compare_controls", "plot_compare_forces",
           "plot_compare_slip"]


def _path_axes(path, tolerance: float, color, ax=None):
    """A figure with the plane (the corridor filled, the path) above, e_y below.

    The plane's panel is as high as the path's extent needs at equal scales (a lane
    change of 30 m by 3.5 m gets a flat panel, not one mostly empty); the corridor is
    seen at its true width in the lower panel. ``ax``: the two axes to draw into
    (default a new figure).
    """
    pad = 0.08 * max(np.ptp(path.x), np.ptp(path.y), 1e-9)
    aspect = (np.ptp(path.y) + 2 * pad) / (np.ptp(path.x) + 2 * pad)
    top = float(np.clip(8.4 * aspect, 1.6, 7.0))  # inches of the plane at 8.4 in wide
    fig, (ax, bx) = subplots(2, 1, figsize=(9, top + 3.2),
                             gridspec_kw={"height_ratios": [top, 2.2]}, ax=ax)
    s = path.s
    lx, ly = path.to_cartesian(s, np.full_like(s, tolerance))
    rx, ry = path.to_cartesian(s, np.full_like(s, -tolerance))
    ax.fill(np.concatenate([lx, rx[::-1]]), np.concatenate([ly, ry[::-1]]), color=color,
            alpha=0.25, label=f"corridor +-{tolerance:g} m")
    ax.plot(path.x, path.y, "k-", lw=0.6, label="path")
    return fig, (ax, bx)


def shade_patches(ax: Axes, patches: Sequence[Patch],
                  where: Callable[[float], float] | None = None) -> None:
    """Shade terrain patches (:class:`~ocp.disturbance.Patch`) on an axis of arc length.

    ``where(s)``: the axis value at arc length ``s`` (default s itself; e.g. the time a
    run passes it). The first three get a legend entry with their values.
    """
    for k, q in enumerate(patches):
        a, b = (q.start, q.end) if where is None else (where(q.start), where(q.end))
        ax.axvspan(a, b, color="C4", alpha=0.12, label=_patch_label(q, k))


def _patch_label(q: Patch, k: int) -> str | None:
    """The legend entry of the k-th patch: its values, for the first three only."""
    what = ", ".join(f"{key} {val:g}" for key, val in q.values.items())
    return f"patch: {what}" if k < 3 else None


def solution_label(res) -> str:
    """What a result's curves are called: ``"optimal"``, or, for a failed solve, what it is.

    A solve that failed (not converged, stopped by a cap) still has the solver's last
    iterate and its re-simulation, written for diagnosis; its figures and animations
    must not call it optimal.
    """
    return "optimal" if res.success else "not converged (last iterate)"


def layout_label(name: str, res) -> str:
    """A comparison's name for layout ``name``'s result, in its figures and animation.

    The name, and if its solve failed, that its curves are no solution.
    """
    return name if res.success else f"{name} (no solution: the solver stopped here)"


def plot_ocp_path(res, path, tolerance: float, title: str = "", ax=None,
                  patches: Sequence[Patch] = ()):
    """Path with its corridor, both CGs (re-simulated), the nodes, the baseline.

    ``patches``: the problem's ground patches, drawn on the path and shaded over e_y.
    """
    fig, (ax, bx) = _path_axes(path, tolerance, "C2", ax)
    for k, q in enumerate(patches):
        s = np.linspace(q.start, min(q.end, path.length), 100)
        px, py = path.to_cartesian(s, np.zeros_like(s))
        ax.plot(px, py, "-", color="C4", lw=6, alpha=0.3, solid_capstyle="butt",
                label=_patch_label(q, k))
    if res.baseline is not None:
        ax.plot(res.baseline["x_front"], res.baseline["y_front"], "-", color="0.6", lw=1,
                label="baseline front CG")
    what = solution_label(res)
    if res.resim is not None:
        ax.plot(res.resim["x_front"], res.resim["y_front"], "C0-", lw=1.2,
                label=f"{what} front CG (re-simulated)")
        for k, u in enumerate(units_in(res.resim.columns)[1:]):  # the units behind
            ax.plot(res.resim[f"x_{u}"], res.resim[f"y_{u}"], f"C{k + 1}--", lw=1,
                    label=f"{what} {u} CG (re-simulated)")
    ax.plot(res["x_front"], res["y_front"], "C0o", ms=2.5, label="optimiser nodes")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("X (m)")
    ax.set_ylabel("Y (m)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title(title or "Optimal path following")
    bx.axhspan(-tolerance * 100, tolerance * 100, color="C2", alpha=0.2)
    shade_patches(bx, patches)
    if res.baseline is not None and "e_y" in res.baseline.columns:
        bx.plot(res.baseline["s_path"], res.baseline["e_y"] * 100, color="0.6", lw=1,
                label="baseline")
    if res.resim is not None and "e_y" in res.resim.columns:
        bx.plot(res.resim["s_path"], res.resim["e_y"] * 100, "C0-", lw=1, label="re-simulated")
    bx.plot(res["s"], res["e_y"] * 100, "C0o", ms=2.5, label="nodes")
    bx.set_xlabel("arc length s (m)")
    bx.set_ylabel("front CG offset e_y (cm)")
    bx.grid(True, alpha=0.3)
    bx.legend(fontsize=7)
    return fig


def _spec(res):
    """The layout declaration of a result (its summary names the layout)."""
    from .layouts import get_layout

    return get_layout(res.summary["layout"])


def plot_ocp_controls(res, title: str = "", ax=None):
    """Controls (piecewise constant) and the steering state against time.

    What is drawn is the layout's (:meth:`~ocp.layouts.LayoutSpec.control_series`,
    :meth:`~ocp.layouts.LayoutSpec.steering_series`): articulated, the commanded
    articulation rate (and freed biases) and the articulation angle; skid steering,
    the rate of the track speed difference and the speed ratio. ``ax``: two axes to
    draw into (controls, steering state); default a new figure.
    """
    spec = _spec(res)
    fig, (ax, bx) = subplots(2, 1, figsize=(9, 6), sharex=True, ax=ax)
    t = res["t"]
    first, *extra = spec.control_series()
    ax.step(t, first.values(res.columns), "C0-", where="post",
            label=f"{first.label}, {solution_label(res)}")
    if res.baseline is not None:
        ax.plot(res.baseline.t, first.values(res.baseline.columns), color="0.6", lw=1,
                label="baseline")
    for k, ser in enumerate(extra):
        if ser.column in res.columns and np.ptp(res[ser.column]) > 0:
            ax.step(t, ser.values(res.columns), f"C{k + 2}-", where="post", label=ser.label)
    ax.set_ylabel(spec.controls_label)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    st = spec.steering_series()
    if res.resim is not None:
        bx.plot(res.resim.t, st.values(res.resim.columns), "C0-", lw=1,
                label=f"{st.short}, re-simulated")
    bx.plot(t, st.values(res.columns), "C0o", ms=2.5, label=f"{st.short}, nodes")
    if res.baseline is not None:
        bx.plot(res.baseline.t, st.values(res.baseline.columns), color="0.6", lw=1,
                label="baseline")
    bx.set_xlabel("time t (s)")
    bx.set_ylabel(st.label)
    bx.grid(True, alpha=0.3)
    bx.legend(fontsize=7)
    fig.suptitle(title or "Optimal controls")
    return fig


def plot_ocp_forces(res, title: str = "", ax=None):
    """Sprocket forces F/G of every track against time."""
    fig, ax = subplots(figsize=(9, 5), ax=ax)
    tracks = []  # (unit, sides drawn as one line, label)
    for u in units_in(res.columns):
        if f"FG_{u}_left" not in res.columns:
            continue
        if same_line(res[f"FG_{u}_left"], res[f"FG_{u}_right"]):  # an open differential
            tracks.append((u, "left", "left = right"))
        else:
            tracks += [(u, "left", "left"), (u, "right", "right")]
    for k, (u, s, name) in enumerate(tracks):
        col = f"FG_{u}_{s}"
        if res.resim is not None:
            ax.plot(res.resim.t, res.resim[col], f"C{k}-", lw=1, label=f"{u} {name} (re-sim.)")
        ax.plot(res["t"], res[col], f"C{k}o", ms=2)
        if res.baseline is not None:
            ax.plot(res.baseline.t, res.baseline[col], ":", color=f"C{k}", lw=0.8)
    ax.axhline(0, color="k", lw=0.5)
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("sprocket force F/G (-); dotted: baseline; markers: nodes")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    ax.set_title(title or "Sprocket forces")
    return fig


def plot_ocp_slip(res, title: str = "", ax=None, patches: Sequence[Patch] = ()):
    """Slip power against time, optimal (re-simulated and nodes) and baseline.

    ``patches``: the problem's ground patches, shaded where the optimal run's front CG
    is inside them (its node times).
    """
    fig, ax = subplots(figsize=(9, 4.5), ax=ax)
    shade_patches(ax, patches, lambda s: float(np.interp(s, res["s"], res["t"])))
    if res.resim is not None:
        ax.plot(res.resim.t, res.resim["slip_power"], "C0-", lw=1,
                label=f"{solution_label(res)} (re-sim.)")
    ax.plot(res["t"], res["slip_power"], "C0o", ms=2.5, label="optimiser nodes")
    if res.baseline is not None:
        ax.plot(res.baseline.t, res.baseline["slip_power"], color="0.6", lw=1,
                label="baseline")
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("slip power (W)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title or "Slip power")
    return fig


#: One line style per layout of a comparison, so that overlapping lines stay visible.
_STYLES = ("-", "--", "-.", ":", (0, (6, 2, 1, 2)), (0, (1, 1)))


def _legend(ax) -> None:
    """A legend where there is a labelled line; else say that nothing was solved."""
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)
    else:
        ax.text(0.5, 0.5, "no layout was solved", transform=ax.transAxes, ha="center",
                va="center", color="0.5")


def _style(k: int, success: bool = True) -> dict:
    return {"color": f"C{k}", "ls": _STYLES[k % len(_STYLES)],
            "lw": 1.4 if success else 0.8, "alpha": 1.0 if success else 0.6}


def plot_compare_paths(results: dict, path, tolerance: float, title: str = "", ax=None):
    """Front-CG paths of every layout's optimum (re-simulated) in the corridor.

    Upper panel: the paths in the plane; lower panel: the lateral offset from the path
    against arc length, where the corridor is visible at its true width.
    """
    fig, (ax, bx) = _path_axes(path, tolerance, "0.5", ax)
    bx.axhspan(-tolerance * 100, tolerance * 100, color="0.5", alpha=0.25)
    for k, (name, res) in enumerate(results.items()):
        if res.resim is None:
            continue
        ax.plot(res.resim["x_front"], res.resim["y_front"], label=layout_label(name, res),
                **_style(k, res.success))
        if "e_y" in res.resim.columns:
            bx.plot(res.resim["s_path"], res.resim["e_y"] * 100, **_style(k, res.success))
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("X (m)")
    ax.set_ylabel("Y (m)")
    ax.grid(True, alpha=0.3)
    _legend(ax)
    ax.set_title(title or "Optimal front-CG paths of each layout")
    bx.set_xlabel("arc length s (m)")
    bx.set_ylabel("front CG offset e_y (cm)")
    bx.grid(True, alpha=0.3)
    return fig


def plot_compare_controls(results: dict, title: str = "", ax=None):
    """Steering inputs against time: one panel per kind of steering of the layouts.

    The panels are the registered layouts' :attr:`~ocp.layouts.LayoutSpec.steering_panel`
    labels (articulation angle; track speed ratio), each layout in its own panel.
    """
    from .layouts import LAYOUTS

    panels = list(dict.fromkeys(s.steering_panel for s in LAYOUTS.values()))
    fig, axes = subplots(len(panels), 1, figsize=(9, 3 * len(panels)), sharex=True, ax=ax)
    axes = np.atleast_1d(axes)
    by_label = dict(zip(panels, axes, strict=True))
    used = dict.fromkeys(axes, False)
    for label, a in by_label.items():
        a.set_ylabel(label)
    for k, (name, res) in enumerate(results.items()):
        if res.resim is None:
            continue
        spec = _spec(res)
        a = by_label[spec.steering_panel]
        a.plot(res.resim.t, spec.steering_series().values(res.resim.columns), label=name,
               **_style(k, res.success))
        used[a] = True
    ax, bx = axes[0], axes[-1]
    for a in axes:
        a.grid(True, alpha=0.3)
        if used[a]:
            a.legend(fontsize=7)
        else:
            a.text(0.5, 0.5, "no layout steered this way", transform=a.transAxes,
                   ha="center", va="center", color="0.5")
    bx.set_xlabel("time (s)")
    ax.set_title(title or "Optimal steering inputs")
    return fig


def plot_compare_forces(results: dict, title: str = "", ax=None):
    """Sprocket forces F/G of each layout's front unit: left track above, right below."""
    fig, (ax, bx) = subplots(2, 1, figsize=(9, 7), sharex=True, ax=ax)
    for k, (name, res) in enumerate(results.items()):
        if res.resim is None:
            continue
        r = res.resim
        ax.plot(r["s_path"], r["FG_front_left"], label=name, **_style(k, res.success))
        bx.plot(r["s_path"], r["FG_front_right"], **_style(k, res.success))
    for a, side in ((ax, "left track F1/G"), (bx, "right track F2/G")):
        a.axhline(0, color="k", lw=0.5)
        a.set_ylabel(f"front unit, {side} (-)")
        a.grid(True, alpha=0.3)
    _legend(ax)
    bx.set_xlabel("arc length s (m)")
    ax.set_title(title or "Sprocket forces of the front unit")
    return fig


def plot_compare_slip(results: dict, weights: dict, title: str = "", ax=None):
    """Slip power per unit weight (W/N = m/s) of each layout's optimum along the path."""
    fig, ax = subplots(figsize=(9, 4.5), ax=ax)
    for k, (name, res) in enumerate(results.items()):
        if res.resim is None:
            continue
        r = res.resim
        ax.plot(r["s_path"], r["slip_power"] / weights[name] * 1000, label=name,
                **_style(k, res.success))
    ax.set_xlabel("arc length s (m)")
    ax.set_ylabel("slip power / total weight (mW/N)")
    ax.grid(True, alpha=0.3)
    _legend(ax)
    ax.set_title(title or "Slip power per unit weight")
    return fig
