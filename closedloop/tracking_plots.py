"""Figures of a tracking comparison and of its Monte Carlo robustness study.

Each function takes results (runs, rows) and returns the figure; none runs anything.

Every function returns its figure and takes ``ax=``: the axes to draw into (as many
as its figure has), else it makes a new figure.
"""

from __future__ import annotations

import numpy as np
from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

from atvsteer.dynamics.plots import subplots
from atvsteer.ocp.plots import shade_patches

__all__ = ["plot_track_offsets", "plot_track_controls", "plot_track_forces",
           "plot_robustness", "plot_mpc", "plot_robust_trade", "LABELS", "plot_estimate"]

#: How each strategy is named in figures and tables.
LABELS = {"open_loop": "optimal, open loop", "lqr": "optimal + LQR",
          "pure_pursuit": "pure pursuit", "mpc": "MPC"}
_STYLE = {"open_loop": dict(color="C3", ls="--"), "lqr": dict(color="C0", ls="-"),
          "pure_pursuit": dict(color="C2", ls="-."), "mpc": dict(color="C1", ls="-")}


def plot_track_offsets(runs: dict, ref, tolerance: float, plan_tolerance: float,
                       title: str = "", ax=None, patches=()):
    """Lateral offset from the path against arc length, the corridor shaded.

    ``runs``: strategy -> SimResult; ``ref``: the profile (its nodes drawn as dots);
    ``patches``: terrain patches of a disturbance to shade (:class:`~ocp.disturbance.Patch`).
    """
    fig, ax = subplots(figsize=(8, 4.2), ax=ax)
    ax.axhspan(-tolerance * 100, tolerance * 100, color="0.85", label="corridor")
    shade_patches(ax, patches)
    if plan_tolerance < tolerance:
        for sgn in (-1, 1):
            ax.axhline(sgn * plan_tolerance * 100, color="0.55", lw=0.8, ls=":",
                       label="planning corridor" if sgn > 0 else None)
    ax.plot(ref.s, ref.X[:, ref.states.index("e_y")] * 100, ".", color="0.3", ms=3,
            label="optimal profile (nodes)")
    for name, run in runs.items():
        ax.plot(run["s_path"], run["e_y"] * 100, lw=1.3, label=LABELS[name], **_STYLE[name])
    ax.set_xlabel("arc length s (m)")
    ax.set_ylabel("lateral offset e_y (cm)")
    ax.grid(True, alpha=0.3)
    ax.set_ylim(-tolerance * 160, tolerance * 160)
    ax.legend(fontsize=7, ncol=2, loc="lower left")
    ax.set_title(title or "Lateral offset of the front CG")
    return fig


def _series(layout: str, control: str):
    """The figure series of one of a layout's controls (values in the plotted unit, label).

    As the layout declares it (:meth:`~ocp.layouts.LayoutSpec.control_series`).
    """
    from atvsteer.ocp.layouts import get_layout

    return next(ser for ser in get_layout(layout).control_series()
                if ser.column == f"u_{control}")


def plot_track_controls(runs: dict, ref, title: str = "", ax=None):
    """The steering control of each strategy against arc length, over the profile's.

    The control the tracking feedback acts on (``ref.steer``), in the layout's unit.
    """
    fig, ax = subplots(figsize=(8, 3.8), ax=ax)
    ser = _series(ref.layout, ref.steer)
    planned = {f"u_{c}": ref.U[:, k] for k, c in enumerate(ref.controls)}
    ax.step(ref.s[:-1], ser.values(planned), where="post", color="0.3", lw=0.9,
            label="optimal profile")
    for name, run in runs.items():
        ax.plot(run["s_path"], ser.values(run.columns), lw=1.1, label=LABELS[name],
                **_STYLE[name])
    ax.set_xlabel("arc length s (m)")
    ax.set_ylabel(ser.label)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title(title or "Steering control")
    return fig


def plot_track_forces(runs: dict, units, title: str = "", ax=None):
    """Sprocket forces of the front unit (and the rear's) against arc length."""
    fig, axes = subplots(len(units), 1, figsize=(8, 2.8 * len(units)), sharex=True, ax=ax)
    axes = np.atleast_1d(axes)
    for ax, unit in zip(axes, units, strict=True):
        for name, run in runs.items():
            fl, fr = run[f"F_{unit}_left"], run[f"F_{unit}_right"]
            # a differential with bias 0 gives equal forces: one line, not a hidden one
            same = np.max(np.abs(fr - fl)) <= 1e-6 * max(np.max(np.abs(fl)), 1.0)
            sides = (("left = right", fl, 1.2),) if same else (("left", fl, 1.2),
                                                                ("right", fr, 0.7))
            for side, f, lw in sides:
                ax.plot(run["s_path"], f / 1e3, lw=lw, label=f"{LABELS[name]}, {side}",
                        **_STYLE[name])
        ax.set_ylabel(f"{unit} sprocket\nforce (kN)")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=6, ncol=3)
    axes[-1].set_xlabel("arc length s (m)")
    axes[0].set_title(title or "Sprocket forces (thick: left track, thin: right track)")
    return fig


def plot_robustness(rows, strategies, tolerance: float, title: str = "", ax=None):
    """Histograms over the Monte Carlo samples: peak |e_y|, slip energy, peak force.

    ``rows``: study rows whose metrics are ``<strategy>.<metric>``.
    """
    fig, axes = subplots(3, 1, figsize=(7, 8), ax=ax)
    what = (("max_abs_e_y_m", 100, "peak |e_y| of a run (cm)"),
            ("slip", 1e-3, "slip energy (kJ)"),
            ("peak_sprocket_force_N", 1e-3, "peak sprocket force (kN)"))
    ok = [r for r in rows if r["status"] != "error"]
    for ax, (metric, f, label) in zip(axes, what, strict=True):
        data = {s: np.array([r["metrics"].get(f"{s}.{metric}", np.nan) for r in ok]) * f
                for s in strategies}
        vals = np.concatenate([d[np.isfinite(d)] for d in data.values()] or [np.zeros(0)])
        if len(vals) == 0:
            continue
        lo, hi = vals.min(), vals.max() * (1 + 1e-9)
        wide = lo > 0 and hi / lo > 20  # a long tail: logarithmic bins keep both ends legible
        space = np.geomspace if wide else np.linspace
        edge = tolerance * f if metric == "max_abs_e_y_m" else None
        if edge is not None and lo < edge < hi:  # the corridor edge is a bin edge
            bins = np.unique(np.concatenate([space(lo, edge, 16), space(edge, hi, 26)]))
        else:
            bins = space(lo, hi, 41 if wide else 31)
        if wide:
            ax.set_xscale("log")
            # ticks at 1, 2, 5 times the powers of ten, as plain numbers
            ax.xaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
            ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
            ax.xaxis.set_minor_formatter(NullFormatter())
        for i, (s, d) in enumerate(data.items()):
            d = d[np.isfinite(d)]
            name = LABELS[s]
            if edge is not None:  # the share inside, so that a hidden outline is still read
                name += f" ({int(np.sum(d <= edge * (1 + 1e-6)))} of {len(d)} inside)"
            # the earlier outlines wider: where two coincide, both colours show
            ax.hist(d, bins=bins, histtype="step", lw=1.0 + 0.5 * (len(data) - 1 - i),
                    label=name, color=_STYLE[s]["color"])
        if metric == "max_abs_e_y_m":
            ax.axvline(tolerance * 100, color="k", lw=1.0, ls=":", label="corridor edge")
        ax.set_xlabel(label)
        ax.set_ylabel("samples")
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=7)
    axes[0].set_title(title or f"Robustness over {len(ok)} samples")
    return fig


def plot_mpc(result, tolerance: float, margin: float, patches=(), title: str = "", ax=None):
    """A closed loop under MPC: lateral offset, steering control and iterations per step.

    ``result``: an :class:`~closedloop.mpc.MpcResult`; the nominal optimum's nodes are drawn
    over the MPC run (the optimiser's plan against the plant). ``patches``: terrain
    patches to shade (:class:`~ocp.disturbance.Patch`).
    """
    fig, axes = subplots(3, 1, figsize=(8, 8), sharex=True, ax=ax)
    run, opt = result.mpc.run, result.optimal
    a = axes[0]
    a.axhspan(-tolerance * 100, tolerance * 100, color="0.85", label="corridor")
    for sgn in (-1, 1):
        a.axhline(sgn * tolerance * (1 - margin) * 100, color="0.55", lw=0.8, ls=":",
                  label="MPC soft limit" if sgn > 0 else None)
    shade_patches(a, patches)
    a.plot(opt["s"], opt["e_y"] * 100, ".", color="0.3", ms=3, label="nominal optimum (nodes)")
    a.plot(run["s_path"], run["e_y"] * 100, lw=1.3, label="MPC on the truth", **_STYLE["mpc"])
    a.set_ylabel("lateral offset e_y (cm)")
    a.set_ylim(-tolerance * 160, tolerance * 160)
    a.legend(fontsize=7, ncol=2, loc="lower left")
    a.grid(True, alpha=0.3)
    a.set_title(title or "Model-predictive steering")
    from atvsteer.ocp.layouts import get_layout

    b = axes[1]
    spec = get_layout(opt.summary["layout"])  # every steering control the MPC moves
    first, *rest = [ser for ser in spec.control_series() if ser.column in run.columns
                    and ser.column[2:] in opt.summary["controls"]]
    unit = first.label.rsplit(" (", 1)[-1]  # the others of the same unit: every joint's
    drawn = [first, *(ser for ser in rest if ser.label.endswith(f" ({unit}"))]
    for k, ser in enumerate(drawn):
        what = ser.label.rsplit(" (", 1)[0]  # "... at joint2": the joint's name
        tag = f" ({what.rsplit(' at ', 1)[-1]})" if len(drawn) > 1 else ""
        ls = ("-", "--", ":", "-.")[k % 4]
        b.step(opt["s"], ser.values(opt.columns), where="post", color="0.3", lw=0.9, ls=ls,
               label="nominal optimum" + tag)
        b.plot(run["s_path"], ser.values(run.columns), lw=1.1, label="MPC" + tag,
               **{**_STYLE["mpc"], "ls": ls})
    b.set_ylabel(first.label if len(drawn) == 1 else f"{spec.controls_label} ({unit}")
    b.legend(fontsize=7)
    b.grid(True, alpha=0.3)
    c = axes[2]
    steps = result.mpc.steps
    s = np.array([r["s"] for r in steps])
    it = np.array([r["iterations"] for r in steps])
    fb = np.array([r["fallback"] for r in steps], bool)
    c.plot(s, it, ".", color="C1", ms=4, label="iterations of the step")
    if fb.any():
        c.plot(s[fb], it[fb], "x", color="C3", ms=6, label="failed: previous plan applied")
    c.set_ylabel("iterations")
    c.set_xlabel("arc length s (m)")
    c.legend(fontsize=7)
    c.grid(True, alpha=0.3)
    return fig


def plot_robust_trade(rows, probability: float, title: str = "", ax=None):
    """The price of robustness: the planned optimum against the in-corridor probability.

    ``rows``: one per planning margin (:func:`closedloop.robust.trade_curve`): ``margin``,
    ``objective`` (the slip energy of the planned optimum, J) and ``in_corridor`` (the
    share of fresh samples the LQR kept inside). The stated probability is a line.
    """
    fig, ax = subplots(figsize=(6.5, 4.2), ax=ax)
    ok = [r for r in rows if np.isfinite(r["objective"])]
    p = np.array([r["in_corridor"] for r in ok]) * 100
    j = np.array([r["objective"] for r in ok]) / 1e3
    ax.plot(p, j, "o-", color="C0")
    for r, x, y in zip(ok, p, j, strict=True):
        tag = "robust" if r.get("robust") else f"margin {r['margin']:.2f}"
        ax.annotate(tag, (x, y), textcoords="offset points", xytext=(4, 4), fontsize=7)
    ax.axvline(probability * 100, color="k", ls=":", lw=1.0,
               label=f"stated probability {probability:.0%}")
    ax.set_xlabel("samples tracked inside the corridor (%)")
    ax.set_ylabel("planned slip energy (kJ)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title(title or "The price of robustness")
    return fig


def plot_estimate(steps, parameters, patches=(), title: str = "", ax=None):
    """The estimator's parameters along the path: estimate, two standard deviations, truth.

    Parameters
    ----------
    steps : list of dict
        MPC step records with the estimator's (``s``, ``est_<name>``, ``est_<name>_sd``
        and, from a simulation, ``true_<name>``).
    parameters : sequence of str
        The estimated parameters (one panel each).
    patches : sequence of Patch
        Terrain patches to shade.
    title : str
        The figure's title.
    ax : Axes, optional
        Draw into this axis (one parameter) instead of a new figure.
    """
    fig, axes = subplots(len(parameters), 1, figsize=(8, 2.6 * len(parameters) + 0.6),
                         sharex=True, ax=ax, squeeze=False)
    s = np.array([r["s"] for r in steps])
    for a, n in zip(np.ravel(axes), parameters, strict=True):
        est = np.array([r[f"est_{n}"] for r in steps])
        sd = np.array([r[f"est_{n}_sd"] for r in steps])
        shade_patches(a, patches)
        a.fill_between(s, est - 2 * sd, est + 2 * sd, color="tab:blue", alpha=0.2, lw=0,
                       label="estimate +/- 2 sd")
        a.plot(s, est, color="tab:blue", lw=1.3, label="estimate")
        if f"true_{n}" in steps[0]:
            a.step(s, [r[f"true_{n}"] for r in steps], where="post", color="k", lw=1.0,
                   ls="--", label="the plant's value")
        fb = np.array([r["estimator_fallback"] for r in steps], bool)
        if fb.any():
            a.plot(s[fb], est[fb], "x", color="tab:red", ms=5, label="fallback")
        a.set_ylabel(n)
        a.grid(True, alpha=0.3)
    first = np.ravel(axes)[0]
    first.legend(fontsize=7, loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=5,
                 frameon=False)
    np.ravel(axes)[-1].set_xlabel("arc length s (m)")
    fig.suptitle(title or "Online estimate of the parameters", fontsize=11)
    return fig
